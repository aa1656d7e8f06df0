"""plant_sim.evaluation.limits on inputs whose answers are known in closed form."""
import math

import numpy as np
import pytest

from plant_sim.evaluation import limits
from plant_sim.physics.params import load_params

T = 1e-3


def _case(gamma, err, delay=0, stable=True):
    return dict(predict=dict(gamma_N_per_V=gamma, predicted_stable=stable), case=dict(extra_delay=delay),
                loops=dict(tdc=dict(rms_force_error_reachable=err, unstable=False)))


def test_gain_spread_is_relative_to_the_nominal_plant():
    nom = _case(50.0, 10.0)
    g = limits.gain_spread(nom, [_case(x, 1.0) for x in (25.0, 50.0, 100.0, 400.0)])
    assert g["min"] == pytest.approx(0.5) and g["max"] == pytest.approx(8.0)
    assert g["max_over_min"] == pytest.approx(16.0)
    assert g["p50"] == pytest.approx(1.5)


def test_error_vs_gain_recovers_a_power_law():
    nom = _case(50.0, 10.0)
    cases = [_case(50.0 * f, 10.0 * f ** 0.7) for f in (0.2, 0.5, 2.0, 5.0)]
    cases += [_case(500.0, 1e6, delay=1)]   # left out
    e = limits.error_vs_gain(nom, cases, loop="tdc")
    assert e["n"] == 4
    assert e["slope"] == pytest.approx(0.7, abs=1e-9)
    assert e["error_at_gamma_x1"] == pytest.approx(10.0, rel=1e-9)


def test_delay_floor_of_a_sine_reference():
    """A reachable sine reference: one period late costs its first difference, the linear
    extrapolation its second difference (2 sin(w T / 2))^n A / sqrt 2."""
    act = load_params("seed").actuator
    n, A, f = 4000, 100.0, 5.0
    k = np.arange(n + 1)
    r = A * np.sin(2 * math.pi * f * k * T)
    trace = dict(r=r[:n], F=np.concatenate(([0.0], r[:n])), x=np.zeros((n + 1, 4)), dt=T)
    d = limits.delay_floor(act, trace, nominal_error_N=1.0, k0=0)
    s = 2.0 * math.sin(math.pi * f * T)
    assert d["one_period_late_N"] == pytest.approx(A * s / math.sqrt(2), rel=2e-3)
    assert d["extrapolated_N"] == pytest.approx(A * s * s / math.sqrt(2), rel=2e-3)
    assert d["one_period_late_over_nominal"] == pytest.approx(d["one_period_late_N"])


def test_oracle_matches_b_hat_to_the_true_plant():
    """kappa = gamma g is the nominal design's on every plant; the piston term in volts (g cT)
    does not move; on the nominal plant the oracle is the design itself."""
    from plant_sim.control import design
    from plant_sim.evaluation import box, uncertainty as U
    p = load_params("seed")
    cfg = design.controller_config(p)
    assert limits.oracle_config(cfg, p.actuator, p.actuator)["tdc_gain_V_per_N"] == pytest.approx(
        cfg["tdc_gain_V_per_N"], rel=1e-12)
    for case in box.sample_cases(5):
        true = U.perturb(p, case).actuator
        o = limits.oracle_config(cfg, p.actuator, true)
        assert U.plant_gain(true)[0] * o["tdc_gain_V_per_N"] == pytest.approx(
            U.plant_gain(p.actuator)[0] * cfg["tdc_gain_V_per_N"], rel=1e-12)
        assert o["tdc_gain_V_per_N"] * o["piston_comp_N_per_mps"] == pytest.approx(
            cfg["tdc_gain_V_per_N"] * cfg["piston_comp_N_per_mps"], rel=1e-12)
        assert o["mode"] == "tdc"
