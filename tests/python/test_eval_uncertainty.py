"""Monte Carlo cases and the TDC stability prediction (plant_sim.evaluation.uncertainty)."""
import math

import numpy as np
import pytest

from plant_sim.evaluation import box, uncertainty as U
from plant_sim.physics.params import load_params, param_sets


def test_cases_are_reproducible_and_inside_the_box():
    a, b = box.sample_cases(50, seed=3), box.sample_cases(50, seed=3)
    assert a == b
    for c in a:
        assert 300 <= c["ms"] <= 600
        assert 0.5 <= c["beta_factor"] <= 1.5 and 0.5 <= c["volume_factor"] <= 1.5
        assert 0.1 <= c["leakage_factor"] <= 10 and 0.7 <= c["flow_gain_factor"] <= 1.3
        assert 0.8 <= c["supply_factor"] <= 1.2 and c["extra_delay"] in (0, 1)
    assert {c["extra_delay"] for c in a} == {0, 1}


def test_the_box_supply_stays_in_every_sets_regulation_band():
    # the sensor monitor learns the pressure sum's reference within Ps (1 +- supply_band): a box
    # case outside it would read as a transducer offset (docs/sensor-monitor.md); the box draws
    # from the smallest band, and the draws span it
    cases = box.sample_cases(200)
    for s in param_sets():
        band = load_params(s).actuator.supply_band
        assert all(abs(c["supply_factor"] - 1.0) <= band for c in cases)
    assert max(abs(c["supply_factor"] - 1.0) for c in cases) > 0.9 * box.supply_band()


def test_perturb_keeps_the_valve_and_the_relief_rule():
    p = load_params("seed")
    q = U.perturb(p, dict(U.NOMINAL, supply_factor=0.8, leakage_factor=3.0, ms=320.0))
    kv = lambda a: a.kq / math.sqrt(a.Ps - a.P0)
    assert kv(q.actuator) == pytest.approx(kv(p.actuator))           # same valve orifice
    assert q.actuator.p_relief < q.actuator.Ps
    assert q.actuator.leakage == pytest.approx(3.0 * p.actuator.leakage)
    assert q.vehicle.ms == 320.0 and q.vehicle.mu == p.vehicle.mu


@pytest.mark.parametrize("phi", [0.0, 0.2, 0.6])
def test_root_test_equals_the_written_condition_without_delay(phi):
    for kappa in np.linspace(0.01, 1.5, 150):
        rho = np.max(np.abs(U.tdc_roots(kappa, phi, 1.0, 0)))
        if abs(rho - 1.0) > 1e-6:
            assert (rho < 1.0) == U.written_condition(kappa, phi, 1.0)


def test_critical_gains():
    assert U.kappa_critical(0.0, 1.0, 0) == pytest.approx(2.0 / 3.0, rel=1e-9)
    assert U.kappa_critical(0.0, 1.0, 1) == pytest.approx((math.sqrt(5) - 1) / 2, rel=1e-9)


def test_nominal_seed_is_inside_the_bound():
    pr = U.predict(load_params("seed").actuator, 0.00527108, 1.0, 0)
    assert pr["predicted_stable"] and 0.3 < pr["kappa"] < 0.5


@pytest.mark.parametrize("phi_hat", [0.0, 0.5, 1.0])
def test_root_test_equals_the_written_condition_for_any_phi_hat(phi_hat):
    for phi in (0.0, 0.3, 0.8):
        for kappa in np.linspace(0.01, 3.0, 120):
            rho = np.max(np.abs(U.tdc_roots(kappa, phi, 1.0, 0, phi_hat)))
            if abs(rho - 1.0) > 1e-6:
                assert (rho < 1.0) == U.written_condition(kappa, phi, 1.0, phi_hat)
