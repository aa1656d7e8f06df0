"""The analytic frequency responses (plant_sim.sim.response) and the law they are built from."""
import numpy as np
import pytest

from plant_sim.control import design
from plant_sim.control.golden import GoldenController, LAW_STATE, linear_law
from plant_sim.physics.params import load_params
from plant_sim.sim import response

SETS = ("seed", "low_leak", "authority")


@pytest.fixture(scope="module", params=SETS)
def case(request):
    p = load_params(request.param)
    return p, design.controller_config(p)


def test_linear_law_is_the_golden_step(case):
    """The state space read off the golden model reproduces it step for step on inputs small
    enough that nothing saturates (scheduler and monitor off, as linear_law assumes)."""
    _, cfg = case
    Ac, Bc, Cc, Dc = linear_law(cfg)
    ctl = GoldenController(dict(cfg, sched_enabled=False, bypass_close_periods=0, osc_max_level=0))
    rng = np.random.default_rng(3)
    y = rng.normal(size=(300, 5)) * np.array([1e-4, 1e-3, 1e-5, 1e-3, 1.0])
    s = None
    for yk in y:
        _, u = ctl.step(yk[:4], yk[4])
        if s is None:       # the contract's first step starts the memory from the inputs
            s = np.array([getattr(ctl, n) for n in LAW_STATE])
            continue
        u_lin = (Cc @ s + Dc @ yk)[0]
        s = Ac @ s + Bc @ yk
        assert u == pytest.approx(u_lin, rel=1e-9, abs=1e-12)
        assert np.allclose(s, [getattr(ctl, n) for n in LAW_STATE], rtol=1e-9, atol=1e-12)


def test_closed_loop_is_stable_and_tracks_the_ideal_lqr_at_low_frequency(case):
    """The sampled loop through the actuator is stable, and below the wheel-hop band where the
    force loop tracks its reference, it rides as the ideal-force LQR (within 1 %); the passive
    curve is the same model with K = 0."""
    p, cfg = case
    Phi, _, _ = response.closed_loop_matrices(p, cfg)
    assert max(abs(np.linalg.eigvals(Phi))) < 1.0
    f = np.array([0.3, 1.0, 3.0])
    r = response.linear_responses(p, cfg, f)
    assert set(r) == set(response.CURVES)
    np.testing.assert_allclose(r["closed_loop"][0], r["lqr_ideal"][0], rtol=0.01)
    np.testing.assert_allclose(r["closed_loop"][1], r["lqr_ideal"][1], rtol=0.01)
    assert np.all(r["lqr_ideal"][0][1:] < r["passive"][0][1:])    # the LQR's reduction near 1 Hz


def test_sampled_response_matches_a_sine_through_the_matrices(case):
    """The frequency response is the steady state of the recursion it is computed from (a sine
    of road velocity driven through Phi, Gamma for 20 s)."""
    p, cfg = case
    Phi, Gam, C = response.closed_loop_matrices(p, cfg)
    T, fi = float(cfg["T_s"]), 2.0
    k = np.arange(int(20.0 / T))
    zrd = np.cos(2 * np.pi * fi * k * T)
    z = np.zeros(Phi.shape[0])
    acc = np.empty(len(k))
    for i, d in enumerate(zrd):
        acc[i] = C @ z
        z = Phi @ z + Gam * d
    tail = slice(len(k) // 2, None)
    amp = np.sqrt(2.0 * np.mean(acc[tail] ** 2))          # per unit road velocity
    h = response.linear_responses(p, cfg, [fi])["closed_loop"][0][0] / (2 * np.pi * fi)
    assert amp == pytest.approx(h, rel=1e-3)
