"""Integrator error of Plant.step against a tight-tolerance solve_ivp (LSODA) reference of the same
model written directly from the equations (plant.reference_rhs), with the same held inputs.

Stated accuracy (max error over the run / max |reference| of that state):
  * nominal operation, valve saturating and reversing, stiff seed pressure pole: < 5e-4;
  * runs through events (tyre lift-off, end-stop contact): < 2e-3, the event instants being
    resolved to dt/EVENT_SUBSTEPS = 0.1 ms.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant_sim.physics import roads
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant, reference_rhs

DT = 1e-3
N = 300  # 0.3 s per case: the reference costs ~1 ms of CPU per step
RTOL = 1e-11
ATOL = [1e-13, 1e-12, 1e-14, 1e-12, 1e-3]  # m, m/s, m, m/s, Pa


def _run(params, actuator, u, zrd):
    plant = Plant(params, DT, actuator=actuator)
    got, ref = [], []
    s = np.zeros(5)
    for k in range(len(u)):
        plant.step(u[k], zrd[k])
        got.append(list(plant.x) + [plant.p_load])
        if actuator == "ideal":
            s[4] = u[k] / params.actuator.Ap  # the force is applied exactly: Pl = fa/Ap held
        sol = solve_ivp(lambda t, y: reference_rhs(params, actuator, y, u[k], zrd[k]), (0.0, DT), s,
                        method="LSODA", rtol=RTOL, atol=ATOL)
        assert sol.success
        s = sol.y[:, -1]
        ref.append(s.copy())
    got, ref = np.array(got), np.array(ref)
    if actuator == "ideal":
        got, ref = got[:, :4], ref[:, :4]
    err = np.abs(got - ref).max(axis=0) / np.abs(ref).max(axis=0)
    return err, plant.events


def _inputs(volts, road_vel, seed=1):
    rng = np.random.default_rng(seed)
    k = np.arange(N)
    u = volts * (np.sin(2 * np.pi * 7 * k * DT) + 0.5 * rng.standard_normal(N))
    zrd = road_vel * (np.sin(2 * np.pi * 1.7 * k * DT) + 0.5 * rng.standard_normal(N))
    return u, zrd


def test_seed_hydraulic_nominal():
    """Seed set (pressure pole ~1.6e4 1/s): the valve saturates and reverses often."""
    p = load_params("seed")
    u, zrd = _inputs(8.0, 0.05)
    err, ev = _run(p, "hydraulic", u, zrd)
    print("seed hydraulic, relative error [x1 x2 x3 x4 Pl]:", np.array2string(err, precision=2))
    assert ev["valve_saturation"] > 0 and ev["lift_off"] == 0 and ev["relief"] == 0
    assert np.all(err < 5e-4), err


def test_low_leak_hydraulic_nominal():
    """Variant set: slow leakage pole, lightly damped ~100 Hz hydraulic-mechanical mode."""
    p = load_params("low_leak")
    u, zrd = _inputs(0.3, 0.05)
    err, ev = _run(p, "hydraulic", u, zrd)
    print("low_leak hydraulic, relative error [x1 x2 x3 x4 Pl]:", np.array2string(err, precision=2))
    assert ev["lift_off"] == 0 and ev["relief"] == 0 and ev["end_stop"] == 0
    assert np.all(err < 5e-4), err


def test_seed_hydraulic_through_lift_off():
    """A 6 cm bump at 15 m/s throws the wheel off the road: free flight and touchdown."""
    p = load_params("seed")
    road = roads.bump(0.06, 1.0, 15.0, N * DT, DT, start=0.05)
    u, _ = _inputs(5.0, 0.0)
    err, ev = _run(p, "hydraulic", u, road.zr_dot)
    print("seed hydraulic lift-off, relative error:", np.array2string(err, precision=2), ev)
    assert ev["lift_off"] > 0
    assert np.all(err < 2e-3), err


def test_ideal_through_end_stop():
    """A force step of 6 kN drives the body onto the extension stop (contact spring)."""
    p = load_params("seed")
    u = np.full(N, 6000.0)
    err, ev = _run(p, "ideal", u, np.zeros(N))
    print("ideal end-stop, relative error:", np.array2string(err, precision=2), ev)
    assert ev["end_stop"] > 0
    assert np.all(err < 2e-3), err
