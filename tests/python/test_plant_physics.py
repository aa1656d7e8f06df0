"""Physics checks of the plant: static equilibrium, passive RMS on white road velocity against the
Lyapunov equation, and the mechanical energy balance."""
import math

import numpy as np
import pytest
import scipy.linalg as sla

from plant_sim.physics import roads
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant
from plant_sim.physics.quarter_car import linear_model, static_tyre_load

DT = 1e-3


@pytest.fixture(scope="module")
def seed():
    return load_params("seed")


@pytest.mark.parametrize("actuator", ["ideal", "hydraulic"])
def test_static_equilibrium_at_rest(seed, actuator):
    """x = 0 is the static equilibrium: zero road, zero command -> stays exactly at rest, with
    the tyre carrying the car's weight (gravity is balanced by the spring preloads)."""
    plant = Plant(seed, DT, actuator=actuator)
    for _ in range(5000):
        plant.step(0.0, 0.0)
    assert np.all(plant.x == 0.0) and plant.p_load == 0.0 and plant.force == 0.0
    assert plant.sprung_accel == 0.0
    v = seed.vehicle
    assert plant.tyre_force == pytest.approx((v.ms + v.mu) * v.g, rel=1e-12)
    assert not plant.saturated and all(n == 0 for n in plant.events.values())


def test_returns_to_equilibrium_and_static_force_deflection(seed):
    """From a displaced start the passive car settles back to x = 0; a constant actuator force F
    settles at x1 = F/ks, x3 = 0 (the wheel sees no net load change: fa is internal)."""
    plant = Plant(seed, DT, actuator="ideal")
    plant.reset(x0=np.array([0.02, 0.1, -0.001, 0.3]))
    for _ in range(6000):
        plant.step(0.0, 0.0)
    assert np.abs(plant.x).max() < 1e-9
    F = 800.0
    for _ in range(8000):
        plant.step(F, 0.0)
    np.testing.assert_allclose(plant.x, [F / seed.vehicle.ks, 0.0, 0.0, 0.0], atol=1e-9)


def test_passive_rms_on_white_road_velocity_matches_lyapunov(seed):
    """Passive car (ideal actuator at 0 N) driven by white road velocity of intensity W: the
    stationary covariance solves A P + P A' + L W L' = 0. 1200 s of 1 kHz simulation: the sampling
    spread (1 sigma over seeds) of the RMS estimates at this length is ~0.85% for the body states
    x1, x2 (slow 1 Hz mode, few independent cycles) and ~0.3% for x3, x4, zs''; the hold of the
    noise over each step lowers the wheel-hop RMS by a systematic ~0.16% (exact discrete Lyapunov)."""
    A, _, L = linear_model(seed.vehicle)
    W = 1e-6  # m^2/s: tyre deflection RMS ~0.1 mm, 20x below lift-off, far from the end-stops
    P = sla.solve_continuous_lyapunov(A, -np.outer(L, L) * W)
    C = np.vstack([np.eye(4), A[1]])
    expect = np.sqrt(np.diag(C @ P @ C.T))
    road = roads.white_velocity(W, 1200.0, DT, seed=7)
    plant = Plant(seed, DT, actuator="ideal")
    s = [0.0] * 5
    for z in road.zr_dot.tolist():
        plant.step(0.0, z)
        x1, x2, x3, x4 = plant.state
        a = plant.sprung_accel
        s[0] += x1 * x1
        s[1] += x2 * x2
        s[2] += x3 * x3
        s[3] += x4 * x4
        s[4] += a * a
    rms = np.sqrt(np.array(s) / len(road))
    err = rms / expect - 1.0
    print("Lyapunov RMS relative error [x1 x2 x3 x4 accel]:", np.array2string(err, precision=4))
    assert all(n == 0 for n in plant.events.values())
    assert np.all(np.abs(err) < 0.03), err


def _energy(v, a, x1, x2, x3, x4):
    e = 0.5 * (v.ms * x2 * x2 + v.mu * x4 * x4 + v.ks * x1 * x1 + v.kt * x3 * x3)
    over = abs(x1) - a.stroke
    if over > 0.0:
        e += 0.5 * a.k_stop * over * over  # end-stop contact spring
    return e


# (mean, amplitude) of the force: small signals, then a push that drives the body onto the upper
# end-stop (x1 = F/ks reaches the stroke at 1.6 kN) while keeping the wheel pressed on the road.
@pytest.mark.parametrize("force_mean, force_amp, hits_stop", [(0.0, 400.0, False),
                                                             (1750.0, 150.0, True)])
def test_energy_balance(seed, force_mean, force_amp, hits_stop):
    """Kinetic + potential energy change = actuator work + road work - damper dissipation.
    Powers are integrated by the trapezoid rule at a 0.1 ms plant step (inputs still held per 1 ms
    sample); the residual is the quadrature error plus, at the stops, the contact switching
    granularity (dt/10)."""
    v, a = seed.vehicle, seed.actuator
    h = 1e-4
    sub = int(round(DT / h))
    plant = Plant(seed, h, actuator="ideal")
    rng = np.random.default_rng(3)
    n = 4000  # 4 s
    # 3 s ramp: the body creeps onto the extension stop; a fast impact there would yank the
    # wheel off the road (lift-off has its own test).
    ramp = np.minimum(np.arange(n) * DT / 3.0, 1.0)
    force = ramp * force_mean + force_amp * np.sin(2 * math.pi * 1.2 * np.arange(n) * DT) \
        + 0.3 * force_amp * rng.standard_normal(n)
    zrd = 0.05 * rng.standard_normal(n)
    x = plant.state
    e0 = _energy(v, a, *x)
    w_act = w_road = diss = 0.0

    def powers(x, fa, zr):
        x1, x2, x3, x4 = x
        vrel, vt = x2 - x4, x4 - zr
        f_tyre = v.kt * x3 + v.bt * vt
        return fa * vrel, -f_tyre * zr, v.bs * vrel * vrel + v.bt * vt * vt

    for k in range(n):
        for _ in range(sub):
            p0 = powers(x, force[k], zrd[k])
            plant.step(force[k], zrd[k])
            x = plant.state
            p1 = powers(x, force[k], zrd[k])
            w_act += 0.5 * h * (p0[0] + p1[0])
            w_road += 0.5 * h * (p0[1] + p1[1])
            diss += 0.5 * h * (p0[2] + p1[2])
    assert (plant.events["end_stop"] > 0) == hits_stop
    assert plant.events["lift_off"] == 0
    residual = _energy(v, a, *x) - e0 - (w_act + w_road - diss)
    scale = abs(w_act) + abs(w_road) + diss
    print(f"energy balance residual {residual / scale:.2e} of {scale:.1f} J (stops: {hits_stop})")
    assert abs(residual) < 1e-4 * scale
