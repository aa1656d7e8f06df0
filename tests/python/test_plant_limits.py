"""Physical limits of the plant: valve-voltage saturation, end-stops, |Pl| < Ps (relief), tyre
lift-off (the tyre cannot pull)."""
import numpy as np
import pytest

from plant_sim.physics import roads
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant

DT = 1e-3


@pytest.fixture(scope="module")
def seed():
    return load_params("seed")


@pytest.fixture(scope="module")
def low_leak():
    return load_params("low_leak")


def test_valve_voltage_saturates(seed):
    a, b = Plant(seed, DT), Plant(seed, DT)
    for _ in range(300):
        a.step(50.0, 0.0)
        b.step(seed.actuator.v_max, 0.0)
        assert a.saturated and not b.saturated
        assert a.p_load == b.p_load and np.array_equal(a.x, b.x)
    assert a.events["valve_saturation"] == 300 and b.events["valve_saturation"] == 0


# 40 kN: more than Ap * Ps, which only a hydraulic actuator would be limited to.
@pytest.mark.parametrize("force", [20000.0, -20000.0, 40000.0])
def test_end_stops_hold(seed, force):
    """A 20 kN ideal force step (12x what the spring needs to reach the stroke) is stopped by the
    contact spring. Energy bound on the penetration d: the force's work F (stroke + d) is at least
    the contact spring's energy k_stop d^2 / 2 (springs, dampers and the tyre only take energy)."""
    act = seed.actuator
    plant = Plant(seed, DT, actuator="ideal")
    worst, in_contact = 0.0, 0
    for _ in range(3000):
        plant.step(force, 0.0)
        worst = max(worst, abs(plant.x[0]))
        if abs(plant.x[0]) > act.stroke:
            in_contact += 1
            assert plant.saturated
    assert in_contact > 0 and plant.events["end_stop"] > 0
    F = abs(force)
    d_max = (F + np.sqrt(F * F + 2.0 * act.k_stop * F * act.stroke)) / act.k_stop
    assert worst < act.stroke + d_max


@pytest.mark.parametrize("force", [8000.0, -8000.0])
def test_end_stop_static_penetration(seed, force):
    """Force ramped up slowly (quasi-static, wheel stays on the road): the body rests on the stop
    at x1 = stroke + (F - ks stroke) / (ks + k_stop)."""
    act, veh = seed.actuator, seed.vehicle
    plant = Plant(seed, DT, actuator="ideal")
    n_ramp, n_hold = 3000, 3000
    x1 = []
    for k in range(n_ramp + n_hold):
        plant.step(force * min(1.0, k / n_ramp), 0.0)
        x1.append(plant.x[0])
        if k >= n_ramp:
            assert plant.saturated
    assert plant.events["lift_off"] == 0
    # Body and wheel locked together by the stop still bounce on the tyre (~11 Hz, damped by bt
    # only): compare the mean over the hold against the static penetration.
    pen = (abs(force) - veh.ks * act.stroke) / (veh.ks + act.k_stop)
    got = abs(np.mean(x1[n_ramp:])) - act.stroke
    assert got == pytest.approx(pen, rel=0.01)


@pytest.mark.parametrize("volts", [10.0, -10.0])
def test_load_pressure_stays_below_supply(low_leak, volts):
    """Variant set at full valve opening: ~7 kN/V static gain would ask for far more than the
    supply allows; Pl is held at the relief setting (< Ps) and the step is flagged saturated."""
    act = low_leak.actuator
    plant = Plant(low_leak, DT)
    hit = 0
    for _ in range(2000):
        plant.step(volts, 0.0)
        assert abs(plant.p_load) <= act.p_relief < act.Ps
        assert abs(plant.force) <= act.Ap * act.p_relief
        hit += plant.saturated
    assert plant.events["relief"] > 0 and hit > 0


def test_hydraulic_lock_on_bump_stays_below_supply(low_leak):
    """Closed valve (0 V) on the low-leak set: the trapped oil is compressed by the piston over a
    bump; the relief valve bounds Pl."""
    act = low_leak.actuator
    plant = Plant(low_leak, DT)
    road = roads.bump(0.05, 0.5, 20.0, 1.0, DT, start=0.1)
    peak = 0.0
    for z in road.zr_dot:
        plant.step(0.0, z)
        peak = max(peak, abs(plant.p_load))
        assert abs(plant.p_load) <= act.p_relief
    assert peak == pytest.approx(act.p_relief) and plant.events["relief"] > 0


def test_tyre_cannot_pull_and_car_lands(seed):
    """A 10 cm, 1 m bump at 20 m/s throws the wheel: the contact force is never negative, is zero
    in flight, and the car returns to static equilibrium after landing."""
    plant = Plant(seed, DT, actuator="ideal")
    road = roads.bump(0.10, 1.0, 20.0, 6.0, DT, start=0.1)
    forces = []
    for z in road.zr_dot:
        plant.step(0.0, z)
        forces.append(plant.tyre_force)
    forces = np.array(forces)
    assert forces.min() >= 0.0
    assert np.count_nonzero(forces == 0.0) > 5 and plant.events["lift_off"] > 0
    assert np.abs(plant.x).max() < 1e-4
    v = seed.vehicle
    assert plant.tyre_force == pytest.approx((v.ms + v.mu) * v.g, rel=1e-3)


def test_linear_tyre_option_can_pull(seed):
    """tyre_lift_off=False is the paper's linear tyre: the same bump makes the contact force
    negative (the tyre pulls) and no lift-off is recorded."""
    plant = Plant(seed, DT, actuator="ideal", tyre_lift_off=False)
    road = roads.bump(0.10, 1.0, 20.0, 1.0, DT, start=0.1)
    forces = []
    for z in road.zr_dot:
        plant.step(0.0, z)
        forces.append(plant.tyre_force)
    assert min(forces) < 0.0 and plant.events["lift_off"] == 0


@pytest.mark.parametrize("u, zrd", [(float("nan"), 0.0), (0.0, float("inf"))])
def test_non_finite_input_refused(seed, u, zrd):
    plant = Plant(seed, DT)
    with pytest.raises(ValueError, match="non-finite"):
        plant.step(u, zrd)
    assert np.all(plant.x == 0.0)  # state untouched
