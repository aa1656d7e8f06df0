"""plant_sim.control.header: float design config -> fixed-point ecu_config_t (run by make test-vectors)."""
import math

import pytest

from plant_sim.control import header as cheader
from plant_sim.control.design import controller_config


@pytest.fixture(scope="module")
def seed():
    return controller_config("seed")


def test_round_trip_within_one_lsb(seed):
    fx = cheader.to_fixed(seed)
    frac = fx["k_frac"]
    assert 16 <= frac <= 30
    for k_si, k_fx, s in zip(seed["K"], fx["k_n_per_count"], cheader.X_SCALE):
        assert abs(k_fx / 2 ** frac - k_si * s) <= 0.5 / 2 ** frac
    assert abs(fx["g_mv_per_n"] / 65536 - seed["tdc_gain_V_per_N"] * 1000) <= 0.5 / 65536
    assert abs(fx["force_limit_n"] / 65536 - seed["force_limit_N"]) <= 0.5 / 65536
    assert fx["t_over_tau_m"] == round(seed["T_s"] / seed["tau_m_s"] * 2 ** 30)
    assert fx["mode"] == "ECU_MODE_TDC"


@pytest.mark.parametrize("pset", ["seed", "low_leak", "authority"])
def test_stability_margin_matches_design(pset):
    cfg = controller_config(pset)
    fx = cheader.to_fixed(cfg)
    assert math.isclose(cheader._stability(fx), cfg["design"]["stability_margin"], rel_tol=1e-4)
    assert cheader.stable_exact(fx)
    assert fx["phi_hat"] == round(cfg["phi_hat"] * 2 ** 30)
    assert 0 <= fx["phi_hat"] <= 2 ** 30


def test_stable_exact_edges(seed):
    fx = dict(cheader.to_fixed(seed), gamma_max_n_per_v=1000 * 65536, t_over_tau_e=2 ** 30)
    assert not cheader.stable_exact(dict(fx, g_mv_per_n=65536, phi_hat=2 ** 29))   # kappa 1, s = 2
    assert cheader.stable_exact(dict(fx, g_mv_per_n=65536, phi_hat=2 ** 29 - 1))
    assert not cheader.stable_exact(dict(fx, g_mv_per_n=2 * 65536, phi_hat=0))
    assert cheader.stable_exact(dict(fx, g_mv_per_n=2 * 65536 - 1, phi_hat=0))


@pytest.mark.parametrize("key,value", [("T_s", 2e-3), ("mode", "pid"), ("K", [1e12, 0, 0, 0]),
                                       ("v_max_V", 12.0), ("tau_e_s", 5e-4), ("tdc_gain_V_per_N", -1.0),
                                       ("phi_hat", 1.5), ("phi_hat", -0.1)])
def test_unrepresentable_configs_raise(seed, key, value):
    with pytest.raises(cheader.HeaderError):
        cheader.to_fixed(dict(seed, **{key: value}))


def test_header_text(seed, tmp_path):
    p = tmp_path / "ctl_config.h"
    cheader.write_header(seed, p)
    text = p.read_text()
    assert "#define CTL_CONFIG_INIT" in text and "Q1.30" in text
    assert "GENERATED" in text and "(< 1)" in text
    assert ".phi_hat = 0," in text


@pytest.mark.parametrize("pset", ["seed", "low_leak", "authority"])
def test_every_set_fits_the_core_with_its_scheduler(pset):
    """Each parameter set's shipped law (mode scheduler included) fits the core's integer fields;
    the scheduler's thresholds are whole vcounts, the golden model's on the same grid."""
    from plant_sim.control.design import controller_config
    from plant_sim.control.header import VREL_SCALE, render, to_fixed
    cfg = controller_config(pset)
    fx = to_fixed(cfg)
    assert fx["sched_enabled"] is True
    for key, fk in (("sched_slow_mps", "sched_slow_vc"), ("sched_fast_mps", "sched_fast_vc")):
        assert fx[fk] * VREL_SCALE == pytest.approx(cfg[key], abs=1e-12)
    assert fx["sched_on_share"] < fx["sched_off_share"]
    assert ".sched_fast_vc" in render(cfg)
    # the road step on the tyre deflection's grid (whole CHS_TireDefl counts), within its range
    from plant_sim.control.header import X_SCALE
    assert fx["sched_step_tc"] * X_SCALE[2] == pytest.approx(cfg["sched_step_m"], abs=1e-12)
    assert 0 < fx["sched_step_tc"] < 32768
    assert ".sched_step_tc" in render(cfg)
