"""The fixed-point estimator's golden model (plant_sim.control.est_golden) and its header
(plant_sim.control.est_header): the committed vectors replay bit for bit, the fixed point follows
the double-precision filter within the rounding bound, and the header refuses what the core
cannot hold. (C == golden bit for bit: tests/firmware/run_vectors.py, `make test-vectors`.)"""
from __future__ import annotations

import numpy as np
import pytest

from plant_sim.control import est_header
from plant_sim.control.est_golden import FixedEstimator, rshift_round
from plant_sim.control.est_vectors import DEFAULT_OUT, compare_float, replay
from plant_sim.control.estimator import STATES, estimator_design
from plant_sim.physics.params import load_params

VECTORS = sorted(DEFAULT_OUT.glob("*.csv"))
# docs/estimator.md, "Fixed-point plan": the rounding per period (<= 8 x 2^-17 counts) through
# the slowest mode (2420 periods) builds at most ~0.15 count of offset.
RMS_TOL_COUNTS = 0.15
MAX_TOL_COUNTS = 0.5


def test_vectors_exist():
    assert {p.stem for p in VECTORS} >= {"seed_drive", "seed_pothole", "authority_drive", "authority_pothole"}


@pytest.mark.parametrize("path", VECTORS, ids=lambda p: p.stem)
def test_golden_replays_vector_bit_for_bit(path):
    assert replay(path) is None


@pytest.mark.parametrize("path", VECTORS, ids=lambda p: p.stem)
def test_fixed_point_follows_float_filter(path):
    r = compare_float(path)
    for name, rms, mx in zip(STATES, r["rms"], r["max"]):
        assert rms <= RMS_TOL_COUNTS, f"{name}: RMS {rms:.3g} counts"
        assert mx <= MAX_TOL_COUNTS, f"{name}: max {mx:.3g} counts"
    assert r["clipped"] <= 1      # the pothole's one clipped w; the drives none


def test_rshift_round_ties_up():
    assert [rshift_round(v, 1) for v in (-3, -2, -1, 0, 1, 2, 3)] == [-1, -1, 0, 0, 1, 1, 2]
    assert rshift_round(-5, 0) == -5


def _fx(pset="seed"):
    p = load_params(pset)
    return est_header.to_fixed(estimator_design(p), p), p


def test_header_formats_and_bounds():
    fx, _ = _fx()
    assert fx["c_q28"][0][4] == 1 << 28          # b_s enters zs'' with 1.0 (Q4.28)
    assert fx["phi_q30"][0][0] < 0 and len(fx["phi_q30"]) == 4   # x's Phi - I only (est.h)
    assert fx["lift_off"] is True
    text = est_header.render(estimator_design(load_params("seed")), load_params("seed"))
    assert "#define EST_CONFIG_INIT" in text and "Do not edit" in text


def test_header_rejects_overflowing_gain():
    p = load_params("seed")
    d = estimator_design(p)
    M = np.asarray(d["M"]) * 1.14   # every entry fits Q6.26 (< 32), the w row sum does not
    with pytest.raises(est_header.EstHeaderError, match="M row 7"):
        est_header.to_fixed(dict(d, M=M.tolist()), p)


def test_header_cli_one_line_error(capsys, tmp_path):
    assert est_header.main(["--params", "nope", "--header", str(tmp_path / "h.h")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("est_header: error:") and "\n" not in err


def test_constant_bias_at_rest_no_drift():
    """At rest with both accelerometers at their rated worst bias the velocities stay at 0
    (60 s), the bias states take the bias (the golden model; the C: tests/firmware/test_est.c)."""
    fx, p = _fx()
    s = p.strut_sensors
    body = round(s.body_accel_bias / s.body_accel_lsb)
    wheel = round(s.wheel_accel_bias / s.wheel_accel_lsb)
    est = FixedEstimator(fx)
    x2 = []
    for _ in range(60000):
        x, _st = est.step((body, wheel, 0), 0, 0)
        x2.append(est.post[1] / 65536.0)
    last = np.asarray(x2[-10000:])
    assert abs(last.mean()) < 1.0 and abs(est.post[4] / 65536.0 - body) < 0.5


def test_innovation_is_the_reading_the_prior_did_not_predict():
    """The first step from reset: z- = 0 predicts no reading (no force, no lift-off term) and no
    lead (each low-pass starts at its first reading), so the innovation is the reading itself in
    Q16.16, and the correction is M times it (scripts/step_signals.py reads it)."""
    fx, _ = _fx()
    est = FixedEstimator(fx)
    y = (120, -340, 55)
    est.step(y, 0, 0)
    assert est.innovation == [v << 16 for v in y]
    assert est.post == [rshift_round(sum(m * e for m, e in zip(row, est.innovation)), est_header.FRAC["m"])
                        for row in fx["m_q26"]]


def test_header_rejects_design_without_the_cores_structure():
    p = load_params("seed")
    d = estimator_design(p)
    Phi = np.asarray(d["Phi"])
    Phi[1, 4] = 1e-3                             # the body-accelerometer bias in x2's dynamics
    with pytest.raises(est_header.EstHeaderError, match="outside x's dynamics"):
        est_header.to_fixed(dict(d, Phi=Phi.tolist()), p)


def test_closed_loop_on_the_fixed_point_estimate():
    """lqg_fx (the golden law on the fixed-point estimate) rides as lqg (on the double one):
    2 s of ISO C at 20 m/s, seed set. The two closed loops part after the first LSB flip, so the
    estimates are compared by their error against the true state: RMS per state within 2 % (+
    half a count) of the double filter's."""
    import warnings

    from plant_sim.physics.roads import from_spec
    from plant_sim.sim.closed_loop import closed_loop
    p = load_params("seed")
    road = from_spec("iso8608:C:20:2:12")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fl, fx = (closed_loop(p, road, run) for run in ("lqg", "lqg_fx"))
    acc = [float(np.sqrt(np.mean(r["accel"] ** 2))) for r in (fl, fx)]
    assert abs(acc[1] / acc[0] - 1.0) < 5e-3
    scale = np.array([1e-5, 1e-4, 1e-6, 2e-4])
    err = [np.sqrt(np.mean((r["x_est"][:, :4] - r["x"][:-1]) ** 2, axis=0)) for r in (fl, fx)]
    assert np.all(err[1] <= 1.02 * err[0] + 0.5 * scale), (err[0] / scale, err[1] / scale)
