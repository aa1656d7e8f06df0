"""PI force loop (plant_sim.control.pi_loop): margins arithmetic, anti-windup, alignment of the error."""
import math

import numpy as np
import pytest

from plant_sim.control import design
from plant_sim.physics.params import load_params
from plant_sim.control.pi_loop import PIForceLoop, closed_loop_poles, loop_margins, margins_ok

T = 1e-3


def test_margins_of_an_integral_loop_on_a_one_step_delay():
    # L(z) = k / (z - 1): GM = 20 log10(2/k), PM = 90 deg - asin-free: crossover where |z-1| = k
    g = 50.0
    for k in (0.2, 0.5, 1.0):
        gm, pm = loop_margins(0.0, k / (g * T), g, 0.0, T)
        assert gm == pytest.approx(20 * math.log10(2.0 / k), abs=0.02)
        w = 2 * math.asin(k / 2)
        assert pm == pytest.approx(90.0 - math.degrees(w) / 2, abs=0.2)


def test_margins_reject_unstable_and_fragile_gains():
    g = 70.0
    assert not margins_ok(1.5 / g, 0.5 / (g * T), g, 0.0, T)
    assert margins_ok(0.2 / g, 0.2 / (g * T), g, 0.0, T)
    assert np.max(np.abs(closed_loop_poles(1.5 / g, 0.5 / (g * T), g, 0.0, T))) > 1


def test_pi_tracks_and_does_not_wind_up():
    cfg = design.controller_config(load_params("seed"))
    gam, phi = cfg["design"]["gamma_nom_N_per_V"], cfg["design"]["phi_nom"]
    pi = PIForceLoop(cfg, 0.3 / gam, 0.3 / (gam * T))
    K1 = cfg["K"][0]
    x = np.array([-300.0 / K1, 0.0, 0.0, 0.0])       # r = +300 N, inside F_lim
    F = 0.0
    for _ in range(200):
        r, u = pi.step(x, F)
        F = phi * F + 0.8 * gam * u                     # 20 % less plant gain than designed
    assert r == pytest.approx(300.0, rel=1e-6)
    assert F == pytest.approx(300.0, rel=1e-3)          # integral action removes the gain error
    # saturation: an unreachable reference must not wind the integrator up beyond v_max
    x = np.array([-5000.0 / K1, 0.0, 0.0, 0.0])
    for _ in range(500):
        r, u = pi.step(x, min(F, 600.0))
        F = phi * F + 0.3 * gam * u
    assert abs(pi.I) <= cfg["v_max_V"] and abs(u) <= cfg["v_max_V"]
