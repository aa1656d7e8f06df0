"""Float golden model of docs/control-law.md (plant_sim.control.golden)."""
import numpy as np
import pytest

from plant_sim.control import design
from plant_sim.control.golden import GoldenController, error_recursion_roots, nyquist_share

from lawcfg import BARE_LAW

T = 1e-3


def _cfg(**kw):
    base = dict(K=[0.0, 0.0, 0.0, 0.0], force_limit_N=1e5, v_max_V=1e6, T_s=T, tau_m_s=T, tau_e_s=T,
                tdc_gain_V_per_N=0.01, piston_comp_N_per_mps=0.0, open_loop_gain_V_per_N=0.01,
                open_loop_piston_V_per_mps=0.0, gamma_max_N_per_V=50.0, phi_hat=1.0, mode="tdc",
                **BARE_LAW)
    base.update(kw)
    return base


def _run(cfg, n, phi, gamma, r_of_k, F0=0.0):
    """Discrete fast actuator F(k+1) = phi F + gamma u; the reference is injected through K
    (x = [1,0,0,0], K1 = -r)."""
    ctl = GoldenController(cfg)
    F, Fs, us = F0, [], []
    for k in range(n):
        cfg_r = r_of_k(k)
        ctl.K[0] = -cfg_r
        _, u = ctl.step(np.array([1.0, 0.0, 0.0, 0.0]), F)
        us.append(u)
        F = phi * F + gamma * u
        Fs.append(F)
    return np.array(Fs), np.array(us), ctl


def test_step_response_converges():
    gamma = 70.0
    cfg = _cfg(tdc_gain_V_per_N=0.5 / gamma)
    F, u, _ = _run(cfg, 200, 0.0, gamma, lambda k: 0.0 if k < 10 else 500.0)
    assert F[-1] == pytest.approx(500.0, abs=1e-6)
    assert np.all(np.abs(F[60:] - 500.0) < 1.0)


def test_paper_example_kappa1_oscillates_kappa05_converges():
    """docs/control-law.md: tau_e = T, B_hat = gamma/T (kappa = 1): roots -1.618, 0.618, oscillation
    at the Nyquist rate; B_hat = 2 gamma/T (kappa = 0.5): roots +/-0.707, converges."""
    gamma = 70.0
    assert sorted(error_recursion_roots(1.0, 0.0, 1.0).real) == pytest.approx([-1.618034, 0.618034], abs=1e-6)
    assert np.abs(error_recursion_roots(0.5, 0.0, 1.0)) == pytest.approx([0.7071068] * 2, abs=1e-6)
    step = lambda k: 0.0 if k < 5 else 100.0
    F1, _, _ = _run(_cfg(tdc_gain_V_per_N=1.0 / gamma), 60, 0.0, gamma, step)
    F05, _, _ = _run(_cfg(tdc_gain_V_per_N=0.5 / gamma), 200, 0.0, gamma, step)
    e1 = F1 - 100.0
    assert np.abs(e1[-1]) > 1e3 * 100.0              # diverges ...
    assert nyquist_share(e1[-20:]) > 0.9             # ... alternating sign each period
    assert np.all(np.sign(e1[-20:-1]) != np.sign(e1[-19:]))
    assert abs(F05[-1] - 100.0) < 1e-9


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.85])
def test_phi_hat_equal_to_plant_pole_is_deadbeat(phi):
    """docs/control-law.md step 4: with tau_m = tau_e = T, phi_hat = phi and g = 1/gamma the loop
    is the exact one-period inverse of F(k+1) = phi F + gamma u (double root at 0): F(k+1) = r(k),
    a step is reached one period after it is issued and held; phi_hat = 1 with that gain is not."""
    gamma = 70.0
    assert np.abs(error_recursion_roots(1.0, phi, 1.0, phi)) == pytest.approx([0.0, 0.0], abs=1e-6)
    step = lambda k: 0.0 if k < 5 else 100.0
    F, _, _ = _run(_cfg(tdc_gain_V_per_N=1.0 / gamma, phi_hat=phi), 60, phi, gamma, step)
    assert np.all(np.abs(F[:5]) < 1e-9)
    assert F[5:] == pytest.approx(100.0, abs=1e-9)      # F[k] is F(k+1): F(6) = r(5)
    F1, _, _ = _run(_cfg(tdc_gain_V_per_N=1.0 / gamma, phi_hat=1.0), 60, phi, gamma, step)
    assert np.max(np.abs(F1[6:] - 100.0)) > 10.0


def test_phi_hat_out_of_range_refused():
    for bad in (-0.01, 1.01):
        with pytest.raises(ValueError, match="phi_hat"):
            GoldenController(_cfg(phi_hat=bad))


def test_saturation_and_anti_windup():
    """With u clipped, the estimate uses the applied (clipped) command: after a long saturated
    episode the loop comes back without the overshoot a wound-up integrator would give."""
    gamma = 70.0
    cfg = _cfg(tdc_gain_V_per_N=0.4 / gamma, v_max_V=10.0, force_limit_N=2000.0)
    ref = lambda k: 1500.0 if 10 <= k < 300 else 300.0     # 1500 N needs 21 V: saturates
    F, u, _ = _run(cfg, 600, 0.0, gamma, ref)
    assert np.max(np.abs(u)) == pytest.approx(10.0)
    assert np.all(np.abs(u) <= 10.0)
    assert np.all(F[20:300] == pytest.approx(700.0))        # held at the authority
    assert abs(F[-1] - 300.0) < 1e-6
    assert np.max(F[300:]) <= 700.0 + 1e-9                  # no wind-up overshoot
    assert np.all(np.abs(F[330:] - 300.0) < 1.0)            # recovers within ~30 periods


def test_force_reference_saturated():
    cfg = _cfg(force_limit_N=600.0)
    ctl = GoldenController(cfg)
    ctl.K = np.array([-1e6, 0, 0, 0])
    r, _ = ctl.step(np.array([1.0, 0, 0, 0]), 0.0)
    assert r == 600.0 and ctl.r_saturated


def test_open_loop_mode_is_static_inverse():
    cfg = _cfg(mode="open_loop", open_loop_gain_V_per_N=0.02, open_loop_piston_V_per_mps=17.0,
               v_max_V=10.0)
    ctl = GoldenController(cfg)
    ctl.K = np.array([-100.0, 0, 0, 0])
    r, u = ctl.step(np.array([1.0, 0.3, 0.0, 0.1]), 0.0)
    assert r == pytest.approx(100.0)
    assert u == pytest.approx(0.02 * 100 + 17.0 * 0.2)


def test_piston_compensation_cancels_vrel_change():
    """On the discrete linear actuator with disturbance -(c/a)(1-phi) vrel, the compensation
    value of design.controller_config (c_hat T B_hat / b_hat) cancels a vrel step exactly in
    the period after it; without it the force is knocked off. (This toy plant has no lag to
    predict: the plain difference, piston_lead = 0; no settling: the law from k = 0.)"""
    cfg = dict(design.controller_config("seed"), piston_lead=0.0, sched_settle_periods=0)
    d = cfg["design"]
    a, b, c = d["a_per_s"], d["b_N_per_sV"], d["c_N_per_m"]
    phi = np.exp(-a * T)
    gamma = b * (1 - phi) / a
    errs = {}
    for comp in (True, False):
        cc = dict(cfg, K=[0.0] * 4, piston_comp_N_per_mps=cfg["piston_comp_N_per_mps"] if comp else 0.0)
        ctl = GoldenController(cc)
        F, err = 0.0, []
        for k in range(100):
            vrel = 0.0 if k < 50 else 0.2
            _, u = ctl.step(np.array([0.0, vrel, 0.0, 0.0]), F)
            F = phi * F + gamma * u - (c / a) * (1 - phi) * vrel
            err.append(F)
        errs[comp] = np.max(np.abs(err[50:]))
    assert errs[True] < 1e-6
    assert errs[False] > 100.0


def test_piston_lead_is_the_predicted_velocity():
    """With lead L the law is the lead-free law fed with vp(k) = vrel(k) + L (vrel(k) - vrel(k-1))
    (the LQR row zeroed so that x only moves the piston term; the force law alone: no scheduler,
    no activation hold)."""
    cfg = dict(design.controller_config("seed"), K=[0.0] * 4, sched_enabled=False,
               bypass_close_periods=0)
    lead = cfg["piston_lead"]
    assert 0.0 < lead <= 1.0
    with_lead, plain = GoldenController(cfg), GoldenController(dict(cfg, piston_lead=0.0))
    rng = np.random.default_rng(5)
    vrel = np.cumsum(rng.normal(0.0, 0.05, 300))
    F = rng.normal(0.0, 30.0, 300)
    v_prev = vrel[0]
    for k in range(300):
        vp = vrel[k] + lead * (vrel[k] - v_prev)
        v_prev = vrel[k]
        _, u1 = with_lead.step(np.array([0.0, vrel[k], 0.0, 0.0]), F[k])
        _, u0 = plain.step(np.array([0.0, vp, 0.0, 0.0]), F[k])
        assert u1 == pytest.approx(u0, rel=1e-9, abs=1e-12)


def _monitored_run(kappa, delay=0, n=3000, fault_end=0, ctl_out=None, **kw):
    """Memoryless plant F(k+1) = gamma u(k - delay), gamma = kappa / g; a smooth 12 Hz reference
    through the LQR row (K = [-1, 0, 0, 0]: r = x1); an input fault reported in every period
    before fault_end. Returns (detune, commands); the controller in ctl_out[0] if given."""
    cfg = _cfg(**{**dict(K=[-1.0, 0.0, 0.0, 0.0], v_max_V=10.0, tdc_gain_V_per_N=0.01, phi_hat=0.0,
                         osc_max_level=6), **kw})
    ctl = GoldenController(cfg)
    if ctl_out is not None:
        ctl_out.append(ctl)
    gamma = kappa / cfg["tdc_gain_V_per_N"]
    F, hist, us = 0.0, [0.0] * (delay + 1), []
    for k in range(n):
        if k < fault_end:
            ctl.input_fault()
        r = 300.0 * np.sin(2 * np.pi * 12.0 * k * T)
        _, u = ctl.step(np.array([r, 0.0, 0.0, 0.0]), F)
        hist.append(u)
        F = gamma * hist[-1 - delay]
        us.append(u)
    return ctl.detune, np.array(us)


def test_oscillation_monitor_as_the_firmware():
    """The firmware's cases (tests/firmware/test_ctl.c): quiet at kappa = 1, one halving for the
    Nyquist oscillation at kappa = 3, one and three for the delayed one at kappa 1.5 and 6,
    capped by osc_max_level, off at 0."""
    assert _monitored_run(1.0)[0] == 0
    d, us = _monitored_run(3.0)
    assert d == 1 and np.max(np.abs(np.diff(us[-200:]))) < 0.5
    assert _monitored_run(3.0, osc_max_level=0)[0] == 0
    assert _monitored_run(1.5, delay=1, n=4000)[0] == 1
    assert _monitored_run(6.0, delay=1, n=4000)[0] == 3
    assert _monitored_run(6.0, delay=1, n=4000, osc_max_level=2)[0] == 2


def test_monitor_level_on_faulty_inputs_is_provisional_as_the_firmware():
    """tests/firmware/test_ctl.c's case: with an input fault in every period before 300 the
    halving is provisional (detune_kept 0) and dropped 4 x 2^osc_shift clean periods after the
    last fault; the oscillation then returns and the clean trip is kept."""
    mem = 4 * 2 ** _cfg()["osc_shift"]
    got = []
    assert _monitored_run(3.0, n=300, fault_end=300, ctl_out=got)[0] == 1 and got[-1].detune_kept == 0
    assert _monitored_run(3.0, n=300 + mem - 1, fault_end=300)[0] == 1
    assert _monitored_run(3.0, n=300 + mem, fault_end=300)[0] == 0
    assert _monitored_run(3.0, n=1500, fault_end=300, ctl_out=got)[0] == 1 and got[-1].detune_kept == 1
    assert _monitored_run(3.0, n=300, ctl_out=got)[0] == 1 and got[-1].detune_kept == 1
