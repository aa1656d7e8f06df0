"""Reachable band of the force-tracking metric (plant_sim.sim.metrics.reachable_force): sub-steps from
the pressure pole, and the band against the plant itself in a closed loop."""
import dataclasses
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant_sim.control import design
from plant_sim.sim import metrics
from plant_sim.sim import closed_loop as sim
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant, reference_rhs
from plant_sim.physics.roads import from_spec


def _open_valve_period(params, F0, v):
    """Reference solution (Radau) of one period from rest with force F0 and the valve held at v:
    (F at the end of the period, vrel at the end of the period)."""
    act = params.actuator
    s0 = [0.0, 0.0, 0.0, 0.0, F0 / act.Ap]
    sol = solve_ivp(lambda t, s: reference_rhs(params, "hydraulic", s, v, 0.0), (0.0, 1e-3),
                    s0, method="Radau", rtol=1e-10, atol=1e-12)
    s1 = sol.y[:, -1]
    return act.Ap * s1[4], np.array([s1[1] - s1[3]])


def _open_valve_bands(params, forces):
    """For each start force F0 and each valve limit: (F0, side, reference F at the end of the
    period, the metric's band edge for that side, vrel at the end of the period)."""
    act = params.actuator
    for F0 in forces:
        for v, side in ((-act.v_max, 0), (act.v_max, 1)):
            F1, vend = _open_valve_period(params, F0, v)
            band = metrics.reachable_force(act, np.array([F0]), np.array([0.0]), vrel_end=vend)
            yield F0, side, F1, band[side][0], vend


def _leaky(leakage):
    p = load_params("seed")
    return dataclasses.replace(p, actuator=dataclasses.replace(p.actuator, leakage=leakage))


@pytest.mark.parametrize("pset", ["seed", "low_leak", "authority"])
def test_substeps_resolve_the_fastest_pole(pset):
    act = load_params(pset).actuator
    n = metrics.band_substeps(act, 1e-3)
    assert n >= 8
    assert metrics.pressure_pole_max(act) * 1e-3 / n <= 1.0
    # the pole bound is at least the leakage pole (the plant's own pole at valve null)
    assert metrics.pressure_pole_max(act) >= 4 * act.beta / act.V * act.leakage


@pytest.mark.parametrize("leakage", [1e-8, 3e-8])
def test_band_of_a_leaky_actuator_matches_reference_solution(leakage):
    """10x / 30x the printed leakage: pressure pole 1.6e5 / 4.8e5 1/s. A fixed 8 RK4 sub-steps per
    millisecond (a h = 20 / 60) is unstable there; the default sub-steps follow the pole."""
    params = _leaky(leakage)
    act = params.actuator
    for F0, side, F1, edge, vend in _open_valve_bands(params, (0.0, 50.0, -80.0)):
        assert edge == pytest.approx(F1, abs=0.5 + 1e-3 * abs(F1))
        old = metrics.reachable_force(act, np.array([F0]), np.array([0.0]), substeps=8,
                                      vrel_end=vend)
        assert not abs(old[side][0] - F1) < 100.0     # what the fixed 8 sub-steps gave


@pytest.mark.parametrize("pset", ["seed", "low_leak"])
def test_reachable_force_matches_plant(pset):
    """The reachable band of the tracking metric is what the plant's equations deliver with the
    valve fully open for one period, given the piston motion during it (start at rest; vrel(T)
    from the reference solution: the force itself moves the wheel within the period)."""
    for _, _, F1, ref, _ in _open_valve_bands(load_params(pset), (0.0, 300.0, -500.0)):
        # vrel is not linear over the period when the force builds up from rest (~t^2): 2.6 %
        # at the extreme (low_leak, 9 kN in one period)
        assert F1 == pytest.approx(ref, abs=2.0 + 0.03 * abs(ref))


def test_band_is_what_the_plant_delivers_in_closed_loop():
    """1 s of the make-sim TDC drive on the seed set (force loop without the scheduler): where the valve was held at +/-v_max the force
    at the end of the period is the band's edge; and the tracking error with the band replaced by
    the exact counterfactual (the plant restarted from its true state and driven one period with
    the valve fully open either way) is the same within 2 %."""
    params = load_params("seed")
    act = params.actuator
    road = from_spec("iso8608:C:20:1:1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the force loop alone (mode scheduler off): the shipped scheduler rides this road passive,
        # and the metric's band is checked where the valve works at its limits
        cfg = dict(design.controller_config(params), sched_enabled=False)
        res = sim.closed_loop(params, road, "tdc", cfg)
    n = len(res["r"])
    vrel = res["x"][:, 1] - res["x"][:, 3]
    lo, hi = metrics.reachable_force(act, res["F"][:n], vrel[:n], road.dt, vrel_end=vrel[1:n + 1])
    F1 = res["F"][1:n + 1]
    up, down = res["u"] >= act.v_max, res["u"] <= -act.v_max
    assert up.sum() > 50 and down.sum() > 50
    assert metrics.rms((F1 - hi)[up]) < 2.0 and metrics.rms((F1 - lo)[down]) < 2.0
    clone = Plant(params, dt=road.dt)
    ex = np.empty((2, n))
    for k in range(n):
        for i, v in enumerate((-act.v_max, act.v_max)):
            clone.reset(x0=res["x"][k], p_load=res["F"][k] / act.Ap)
            clone.step(v, road.zr_dot[k])
            ex[i, k] = clone.force
    assert np.all(ex[0] <= ex[1])
    e_rule = metrics.rms(F1 - np.clip(res["r"], lo, hi))
    e_exact = metrics.rms(F1 - np.clip(res["r"], ex[0], ex[1]))
    assert e_rule == pytest.approx(e_exact, rel=0.02)
    assert math.isfinite(e_rule) and e_rule > 0


def test_tracking_counts_only_the_periods_the_force_loop_ran():
    """The ride scheduler's passive periods (valve 0 V, bypass open) track nothing: with the mask,
    an error made only there does not count, and their share is reported."""
    act = load_params("seed").actuator
    n = 200
    r = np.full(n, 100.0)
    F = np.full(n + 1, 100.0)
    F[1 + n // 2:] = 0.0                    # the second half rides passive: F(k+1) = 0
    vrel = np.zeros(n + 1)
    active = np.arange(n) < n // 2
    masked = metrics.force_tracking(act, r, F, vrel, active=active)
    assert masked["strut_passive_share"] == 0.5
    assert masked["rms_force_error_unclipped"] == 0.0
    whole = metrics.force_tracking(act, r, F, vrel)
    assert whole["strut_passive_share"] == 0.0 and whole["rms_force_error_unclipped"] > 50.0
