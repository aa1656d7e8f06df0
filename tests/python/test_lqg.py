"""The estimated-state controller: the strut's sensors, the steady-state Kalman estimator and the golden
estimated-state controller (plant_sim.physics.sensors.StrutSensors, plant_sim.control.estimator,
plant_sim.control.lqg)."""
import dataclasses
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from plant_sim.control import design
from plant_sim.control import estimator as estimator_cli
from plant_sim.control.estimator import (N_X, STATES, Estimator, EstimatorError, estimator_design,
                                         load_estimator)
from plant_sim.control.golden import GoldenController
from plant_sim.control.lqg import GoldenLqgController
from plant_sim.paths import STRUT_SENSORS_FILE
from plant_sim.physics.params import PARAMS_DIR, ParamsError, load_params, load_strut_parts, param_sets
from plant_sim.physics.plant import Plant
from plant_sim.physics.quarter_car import linear_model
from plant_sim.physics.roads import from_spec
from plant_sim.physics.sensors import SensorRangeWarning, StrutSensors, strut_channels
from plant_sim.sim.closed_loop import closed_loop

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
import lqg_matrix  # noqa: E402

T = 1e-3


def _quiet(params):
    """The parameter set with no noise, bias or lag on the strut sensors (LSB and rails kept)."""
    s = params.strut_sensors
    zero = {f.name: 0.0 for f in dataclasses.fields(s) if f.name.endswith(("_noise", "_bias"))}
    wide = {f.name: 1e9 for f in dataclasses.fields(s) if f.name.endswith("_bandwidth")}
    return dataclasses.replace(params, strut_sensors=dataclasses.replace(s, **zero, **wide))


# ------------------------------------------------------------------------------ sensors
class FakePlant:
    """What StrutSensors reads of a plant, set by hand."""
    def __init__(self, travel=0.0, p_load=0.0, body=0.0, wheel=0.0):
        self.state, self.p_load = (travel, 0.0, 0.0, 0.0), p_load
        self.sprung_accel, self.unsprung_accel = body, wheel


def test_every_set_has_the_one_parts_file_and_an_override_is_checked(tmp_path):
    parts = load_strut_parts()
    for name in param_sets():
        assert dataclasses.asdict(load_params(name).strut_sensors) == parts.values
    seed = (PARAMS_DIR / "seed.toml").read_text()
    f = tmp_path / "car.toml"
    f.write_text(seed + "[strut_sensors]\nbody_accel_bias = -0.3\n")
    got = load_params(f).strut_sensors
    assert got.body_accel_bias == -0.3 and got.wheel_accel_bias == parts.values["wheel_accel_bias"]
    for line, msg in [("body_accel_bais = 0.3", r"unknown key 'strut_sensors\.body_accel_bais'"),
                      ("height_lsb = -1e-4", r"'strut_sensors\.height_lsb' must be >= 0"),
                      ("pressure_noise = 1e9", r"strut_sensors\.pressure_noise = 1000000000\.0 is outside its "
                                               r"physical range \[0, 1e\+06\] \(strut_sensors\.toml\)")]:
        f.write_text(seed + f"[strut_sensors]\n{line}\n")
        with pytest.raises(ParamsError, match=msg):
            load_params(f)


def test_the_parts_file_names_a_missing_or_unknown_key(tmp_path):
    text = STRUT_SENSORS_FILE.read_text()
    f = tmp_path / "parts.toml"
    for old, new, msg in [("lsb = 0.239 ", "", r"missing key 'wheel_accel\.lsb'"),
                          ("bias = [-0.1, 0.1]", "", r"missing key 'height\.physical\.bias'"),
                          ("range = 29.4 ", "rnage = 29.4 ", r"unknown key 'body_accel\.rnage'"),
                          ("bias = 1.0e4 ", "bias = 1.0e8 ", r"pressure_bias = 100000000\.0 is outside")]:
        assert old in text, old
        f.write_text(text.replace(old, new, 1))
        with pytest.raises(ParamsError, match=msg):
            load_strut_parts(f)


def test_unsprung_accel_is_the_wheel_velocity_slope():
    p = load_params("seed")
    plant = Plant(p)
    road = from_spec("iso8608:C:20:1:3")
    for k in range(300):
        a0, v0 = plant.unsprung_accel, plant.state[3]
        plant.step(1.0, road.zr_dot[k])
        # trapezoid of the end-point accelerations against the exact velocity change
        slope = (plant.state[3] - v0) / T
        assert slope == pytest.approx(0.5 * (a0 + plant.unsprung_accel), abs=0.05 * abs(slope) + 0.5)


def test_noise_free_strut_sensors_read_the_plant_on_their_lsb():
    p = _quiet(load_params("authority"))
    plant = Plant(p)
    for k in range(80):
        plant.step(3.0, 0.1 * math.sin(0.05 * k))
    m = StrutSensors(p, seed=0, T=T).measure(plant)
    s = p.strut_sensors
    for got, true, lsb in ((m.body_accel, plant.sprung_accel, s.body_accel_lsb),
                           (m.wheel_accel, plant.unsprung_accel, s.wheel_accel_lsb),
                           (m.travel, plant.state[0], s.height_lsb)):
        assert abs(got - true) <= 0.5 * lsb + 1e-12
        assert abs(got / lsb - round(got / lsb)) < 1e-6
    # force from the two chamber pressures: each rounded to its LSB
    assert abs(m.force - plant.force) <= p.actuator.Ap * s.pressure_lsb + 1e-9


def test_strut_sensor_bias_noise_and_rails():
    p = load_params("seed")
    s = p.strut_sensors
    plant = Plant(p)                                  # at rest: every true value 0 (Pl = 0)
    sens = StrutSensors(p, seed=4, T=T)
    ms = [sens.measure(plant) for _ in range(4000)]
    body = np.array([m.body_accel for m in ms])
    force = np.array([m.force for m in ms])
    chans = {c.name: c for c in strut_channels(p, T)}
    assert body.mean() == pytest.approx(s.body_accel_bias, abs=3e-3)
    # the pressure biases are of opposite sign: the force sees twice one of them
    assert force.mean() == pytest.approx(2.0 * p.actuator.Ap * s.pressure_bias, abs=2.0)
    # noise density through the first-order low-pass (the LSB is coarser than this part's noise
    # only for the wheel accelerometer, so check the body's)
    pole = chans["body_accel"].pole
    sd = chans["body_accel"].sd * math.sqrt((1 - pole) / (1 + pole))
    assert body.std() == pytest.approx(math.hypot(sd, s.body_accel_lsb / math.sqrt(12)), rel=0.15)
    # beyond the part's range: clipped to the rail, counted, warned once
    beyond = FakePlant(travel=1.5 * s.height_range)
    sens = StrutSensors(p, seed=4, T=T)
    with pytest.warns(SensorRangeWarning, match="height"):
        m = sens.measure(beyond)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sens.measure(beyond)
    assert m.travel == pytest.approx(round(s.height_range / s.height_lsb) * s.height_lsb)
    assert sens.saturation_counts["height"] == 2


# ------------------------------------------------------------------------------ estimator
def test_estimator_is_built_on_the_lqr_model_and_is_stable():
    p = load_params("seed")
    d = estimator_design(p, T)
    A, B, _ = linear_model(p.vehicle)
    Phi = np.asarray(d["Phi"])
    assert np.allclose(Phi[:N_X, :N_X], sla.expm(np.asarray(A) * T), rtol=1e-12, atol=1e-14)
    assert np.asarray(d["M"]).shape == (len(STATES), 3)
    assert d["spectral_radius"] < 1.0
    assert np.asarray(d["C"])[0, :N_X] == pytest.approx(np.asarray(A)[1])   # zs'' = A[1] x + B[1] F


def test_estimator_file_errors_name_the_key(tmp_path):
    f = tmp_path / "est.toml"
    f.write_text('[process]\nroad_class = "Q"\nspeed_mps = 20.0\nbody_bias_walk = 0.1\n'
                 'wheel_bias_walk = 0.1\nforce_offset_walk = 1.0\n[model]\nlift_off = true\n')
    with pytest.raises(EstimatorError, match=r"road_class 'Q' is not one of A, B, C, D, E"):
        load_estimator(f)
    f.write_text(f.read_text().replace('"Q"', '"C"').replace("speed_mps = 20.0", "speed_mps = -1"))
    with pytest.raises(EstimatorError, match=r"\[process\]\.speed_mps must be a number > 0"):
        load_estimator(f)
    f.write_text("[process]\n[model]\n")
    with pytest.raises(EstimatorError, match="missing key 'road_class'"):
        load_estimator(f)


def _rest_drive(pset: str, sign: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """The car at rest on a flat road, the strut sensors with both accelerometer biases at sign x
    the rated worst, the estimator alone: (t, z+ per period)."""
    p = lqg_matrix.with_bias_sign(load_params(pset), sign)
    plant = Plant(p)
    sens = StrutSensors(p, seed=5, T=T)
    est = Estimator(estimator_design(p, T))
    n = int(round(seconds / T))
    z = np.empty((n, len(STATES)))
    for k in range(n):
        m = sens.measure(plant)
        z[k] = est.update(m.y, m.force)
        est.predict(m.force)
        plant.step(0.0, 0.0)
    return np.arange(n) * T, z


@pytest.mark.parametrize("sign", (1.0, -1.0))
def test_velocities_do_not_drift_with_the_rated_worst_accelerometer_bias(sign):
    """The target: no drift of the estimated velocities over 60 s with a constant bias at the rated
    worst value. The true velocities are 0; a raw integral would be off by 29 m/s (body)."""
    t, z = _rest_drive("seed", sign, 60.0)
    last = t >= 50.0
    for i in (1, 3):                                      # x2 = zs', x4 = zu'
        assert abs(np.mean(z[last, i])) < 1e-3            # m/s, the last 10 s
        slope = np.polyfit(t[t >= 10.0], z[t >= 10.0, i], 1)[0]
        assert abs(slope) < 1e-5                          # m/s per s after the first 10 s
    s = load_params("seed").strut_sensors
    assert z[-1, 4] == pytest.approx(sign * s.body_accel_bias, rel=0.05)   # bias estimated


def test_estimator_recovers_after_tyre_lift_off():
    """The pothole lifts the wheel (x3 unobservable while airborne); back on the road the
    tyre-deflection estimate returns to the true one."""
    p = load_params("authority")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = closed_loop(p, from_spec("pothole:0.04:0.5:20:3:0.5"), "lqg", design.controller_config(p))
    truth, est = res["x"][:-1], res["x_est"]
    assert res["events"]["lift_off"] > 0
    assert np.all(np.isfinite(est))
    tail = res["t"][:-1] >= 2.5                           # the pothole is at 0.5 s
    assert np.sqrt(np.mean((est[tail, 2] - truth[tail, 2]) ** 2)) < 5e-4    # m, 0.5 mm


# ------------------------------------------------------------------------------ controller
def test_lqg_controller_is_the_golden_model_on_the_estimate():
    p = load_params("seed")
    cfg = design.controller_config(p)
    d = estimator_design(p, T)
    lqg = GoldenLqgController(cfg, d)
    ref, est = GoldenController(cfg), Estimator(d)
    rng = np.random.default_rng(3)
    for _ in range(200):
        y, F = rng.normal(size=3) * (1.0, 10.0, 1e-3), float(rng.normal() * 100.0)
        got = lqg.step(y, F)
        est.update(y, F)
        assert got == ref.step(est.x, F)
        est.predict(F)
        assert np.array_equal(lqg.x_hat, est.posterior)


@pytest.mark.parametrize("pset, spec, full, estimated", [
    ("authority", "iso8608:B:20:10:12", "tdc", "lqg"),           # the shipped law, estimated
    ("seed", "iso8608:B:10:10:12", "lqr_ideal", "lqg_ideal"),    # the estimator's own cost
])
def test_estimate_keeps_most_of_the_full_state_reduction_on_an_untuned_road(pset, spec, full,
                                                                            estimated):
    """lqg: the golden law on x_hat beside tdc on the bus's full state; lqg_ideal: the ideal
    force actuator driven by -K x_hat beside lqr_ideal (-K x_meas), i.e. without the force loop."""
    p = load_params(pset)
    road = from_spec(spec)
    cfg = design.controller_config(p)
    rms = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for run in ("passive", full, estimated):
            res = closed_loop(p, road, run, None if run == "passive" else cfg)
            rms[run] = float(np.sqrt(np.mean(res["accel"] ** 2)))
    assert "x_est" in res
    share = (1 - rms[estimated] / rms["passive"]) / (1 - rms[full] / rms["passive"])
    assert share >= lqg_matrix.SHARE_MIN


def test_matrix_verdict():
    row = {"passive": {"accel": 1.0, "tyre": 1.0},
           "tdc": {"accel": 0.8, "tyre": 1.1},
           "lqg": {"accel": 0.81, "tyre": 1.16, "lifted_share": 0.0,
                   **{k: 0.0 for k in lqg_matrix.EST_KEYS}}}
    v = lqg_matrix.verdict(row)
    assert v["share"] == pytest.approx(0.95)
    assert v["met"] is False                              # tyre +16 % > +15 %
    row["lqg"]["tyre"] = 1.1
    assert lqg_matrix.verdict(row)["met"] is True
    row["tdc"]["accel"] = 1.01                            # tdc no better than passive: not scored
    assert lqg_matrix.verdict(row)["met"] is None


def test_closed_loop_uses_the_estimator_design_it_is_given():
    """closed_loop(estimator=...): the default is the design for `params`; a design for other
    sensors (a mismatch study) is the one the drive runs."""
    p = load_params("seed")
    road = from_spec("iso8608:B:10:1:2")
    cfg = design.controller_config(p)
    mism = dataclasses.replace(p, strut_sensors=dataclasses.replace(p.strut_sensors,
                                                                     body_accel_bandwidth=50.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = closed_loop(p, road, "lqg", cfg)
        same = closed_loop(p, road, "lqg", cfg, estimator=estimator_design(p, T))
        other = closed_loop(p, road, "lqg", cfg, estimator=estimator_design(mism, T))
    assert np.array_equal(base["x_est"], same["x_est"])
    assert not np.array_equal(base["x_est"], other["x_est"])
