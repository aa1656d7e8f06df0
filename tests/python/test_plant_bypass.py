"""Bypass valve (normally open, between the chambers: the strut's passive path).

* closed (the default, bypass_open=False) the plant is the one without a bypass, bit for bit;
* the opening follows the command with the parameter file's open/close times;
* held open the integrator matches the equations (solve_ivp on reference_rhs) like the closed plant;
* open with the valve at 0 V the strut is a weak damper Ap^2 kas/(L + Lb), a few percent of bs on
  every parameter set, so the safe state rides like the passive car.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant_sim.physics import roads
from plant_sim.physics.actuator import open_bypass_damping
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import BYPASS_LEVELS, Plant, reference_rhs

SETS = ("seed", "low_leak", "authority")
DT = 1e-3


def _drive(plant, u, zrd, bypass=None):
    out = []
    for k in range(len(zrd)):
        if bypass is None:
            plant.step(u[k], zrd[k])
        else:
            plant.step(u[k], zrd[k], bypass[k])
        out.append(list(plant.x) + [plant.p_load])
    return np.array(out)


@pytest.mark.parametrize("name", SETS)
def test_closed_bypass_is_the_plant_without_one(name):
    """bypass_open=False and the two-argument call give identical floats, and the opening stays 0."""
    p = load_params(name)
    road = roads.from_spec("iso8608:C:20:1:4")
    rng = np.random.default_rng(3)
    u = rng.uniform(-12.0, 12.0, len(road))
    a = _drive(Plant(p, DT), u, road.zr_dot)
    plant = Plant(p, DT)
    b = _drive(plant, u, road.zr_dot, [False] * len(road))
    assert np.array_equal(a, b)
    assert plant.bypass_opening == 0.0


@pytest.mark.parametrize("name", SETS)
def test_opening_follows_command_with_its_times(name):
    p = load_params(name)
    byp = p.bypass
    plant = Plant(p, DT)
    n_open = math.ceil(byp.open_time / DT - 1e-9)
    seen = []
    for _ in range(n_open):
        plant.step(0.0, 0.0, True)
        seen.append(plant.bypass_opening)
    assert np.all(np.diff(seen) > 0.0)
    assert seen[-1] == pytest.approx(1.0)
    assert seen[-2] < 1.0
    n_close = math.ceil(byp.close_time / DT - 1e-9)
    for _ in range(n_close - 1):
        plant.step(0.0, 0.0, False)
    assert 0.0 < plant.bypass_opening < 1.0
    plant.step(0.0, 0.0, False)
    assert plant.bypass_opening == pytest.approx(0.0, abs=1e-12)
    plant.reset(bypass_opening=1.0)
    assert plant.bypass_opening == 1.0
    with pytest.raises(ValueError):
        plant.reset(bypass_opening=1.5)


@pytest.mark.parametrize("name", ("seed", "low_leak"))
def test_open_bypass_integrator_matches_equations(name):
    """Bypass held open (level BYPASS_LEVELS) with the valve moving: same accuracy as closed."""
    p = load_params(name)
    plant = Plant(p, DT)
    plant.reset(bypass_opening=1.0)
    n = 150
    t = np.arange(n) * DT
    u = 8.0 * np.sin(2 * np.pi * 15 * t)
    zrd = 0.3 * np.sin(2 * np.pi * 4 * t)
    s = np.zeros(5)
    got, ref = [], []
    for k in range(n):
        plant.step(u[k], zrd[k], True)
        got.append(list(plant.x) + [plant.p_load])
        sol = solve_ivp(lambda _t, y: reference_rhs(p, "hydraulic", y, u[k], zrd[k], 1.0), (0.0, DT),
                        s, method="LSODA", rtol=1e-11, atol=[1e-13, 1e-12, 1e-14, 1e-12, 1e-3])
        assert sol.success
        s = sol.y[:, -1]
        ref.append(s.copy())
    got, ref = np.array(got), np.array(ref)
    err = np.abs(got - ref).max(axis=0) / np.abs(ref).max(axis=0)
    print(f"\n{name} bypass open, max error / range: {np.array2string(err, precision=2)}")
    assert err.max() < 5e-4
    assert BYPASS_LEVELS >= 8


@pytest.mark.parametrize("name", SETS)
def test_open_strut_is_a_weak_damper(name):
    """Valve at 0 V, bypass open, steady piston velocity: F = -Ap^2 kas/(L+Lb) vrel, and that damping
    is a few percent of the vehicle's bs (it is 15 N s/m = 0.5 % by design)."""
    p = load_params(name)
    a, b = p.actuator, p.bypass
    c_open = open_bypass_damping(a, b)
    assert c_open < 0.02 * p.vehicle.bs
    plant = Plant(p, DT)
    plant.reset(x0=[0.0, 0.2, 0.0, 0.0], bypass_opening=1.0)
    plant.step(0.0, 0.0, True)
    vrel = plant.x[1] - plant.x[3]
    assert plant.force == pytest.approx(-c_open * vrel, rel=2e-2)
    # closed, the same strut at 0 V: leakage only, the (much) stiffer damper (or a locked strut)
    plant.reset(x0=[0.0, 0.2, 0.0, 0.0])
    plant.step(0.0, 0.0)
    assert abs(plant.force) > 5.0 * c_open * abs(vrel)
