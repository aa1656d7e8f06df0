"""LQR design and TDC stability condition (plant_sim.control.design)."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from plant_sim.control import design
from plant_sim.control.golden import error_recursion_roots, jury_stable

from lawcfg import BARE_LAW

ROOT = Path(__file__).resolve().parents[2]


def _hamiltonian_lqr(A, B, Q, M, r):
    """Independent solution: stable invariant subspace of the Hamiltonian of the cross-weighted
    problem (eliminate the cross term: A_ = A - B r^-1 M', Q_ = Q - M r^-1 M')."""
    Ri = 1.0 / r
    A_ = A - Ri * B @ M.T
    Q_ = Q - Ri * M @ M.T
    H = np.block([[A_, -Ri * B @ B.T], [-Q_, -A_.T]])
    w, V = np.linalg.eig(H)
    Vs = V[:, w.real < 0]
    assert Vs.shape[1] == 4
    P = np.real(Vs[4:, :] @ np.linalg.inv(Vs[:4, :]))
    return (Ri * (B.T @ P + M.T)).ravel()


@pytest.mark.parametrize("pset", ["seed", "low_leak"])
def test_lqr_matches_independent_riccati(pset):
    p = design.load(pset)
    A, B, _ = design._abl(p.vehicle)
    rho = design.load_weights()
    K, P = design.lqr_gain(A, B, rho, p.vehicle.ms)
    Q, M, r = design.lqr_matrices(A, B, rho, p.vehicle.ms)
    K_h = _hamiltonian_lqr(A, B, Q, M, r)
    assert np.max(np.abs(K - K_h) / np.abs(K_h)) < 1e-6
    control = pytest.importorskip("control")
    K_c, _, _ = control.lqr(A, B, Q, np.array([[r]]), M)
    assert np.max(np.abs(K - np.ravel(K_c)) / np.abs(np.ravel(K_c))) < 1e-6
    # closed loop stable
    assert np.all(np.linalg.eigvals(A - B @ K.reshape(1, 4)).real < 0)


def test_local_models_match_plant_modules():
    from plant_sim.physics import actuator
    from plant_sim.physics import quarter_car
    p = design.load("seed")
    A, B, L = quarter_car.linear_model(p.vehicle)
    A2, B2, L2 = design.linear_model(p.vehicle)
    assert np.allclose(A, A2) and np.allclose(B, B2.ravel()) and np.allclose(L, L2.ravel())
    lin, mine = actuator.linearised(p.actuator), design.actuator_linear(p.actuator)
    for k in ("a", "b", "c", "gain_static"):
        assert mine[k] == pytest.approx(lin[k], rel=1e-12)


def test_design_point_lyapunov():
    """The weights' design point on white road velocity (ideal force, Lyapunov): less sprung
    acceleration, bounded tyre deflection and travel (the 15 %/15 % target itself is checked on
    the ISO 8608 road by tests/python/test_sim.py)."""
    p = design.load("seed")
    A, B, L = design._abl(p.vehicle)
    K, _ = design.lqr_for(p)
    pas, act = design.lyapunov_rms(A, B, L, np.zeros(4)), design.lyapunov_rms(A, B, L, K)
    # design point of lqr_weights.toml (rho3 1.3e6, grip first): accel 0.879,
    # tyre 1.084, travel 0.974 (rho3 1.2e6 before: 0.860, 1.100, 0.986). The pins follow the
    # chosen point: a little less acceleration reduction, less tyre deflection.
    assert act[0] / pas[0] < 0.89
    assert act[2] / pas[2] < 1.09
    assert act[1] / pas[1] < 1.02


def _closed_loop_radius(kappa, phi, ke, phi_hat, km=1.0):
    """Spectral radius of the whole regulation loop (states F(k), F(k-1), u(k-1), xm(k); plant
    F(k+1) = phi F + gamma u with gamma = 1, g = kappa), built from the law itself rather than
    from the polynomial of docs/control-law.md."""
    du = np.array([-kappa * (phi_hat + ke), kappa * phi_hat, 0.0, kappa * (ke - km)])
    uk = du + np.array([0.0, 0.0, 1.0, 0.0])
    A = np.array([phi * np.array([1.0, 0, 0, 0]) + uk, [1.0, 0, 0, 0], uk, [0, 0, 0, 1.0 - km]])
    return np.max(np.abs(np.linalg.eigvals(A)))


@pytest.mark.parametrize("phi", [0.0, 0.2, 0.85])
@pytest.mark.parametrize("phi_hat", [0.0, 0.3, 0.6, 1.0])
def test_stability_condition_matches_eigenvalues(phi, phi_hat):
    """Jury's condition of docs/control-law.md equals |roots| < 1 of the error recursion and of
    the whole loop, and the configuration check (phi = 0 worst case) never accepts an unstable
    loop."""
    for ke in (0.1, 0.5, 1.0):
        for kappa in np.linspace(0.02, 6.0, 150):
            rad = np.max(np.abs(error_recursion_roots(kappa, phi, ke, phi_hat)))
            if abs(rad - 1.0) < 1e-9:
                continue          # on the boundary: floating-point coin toss
            stable = rad < 1.0
            assert jury_stable(kappa, phi, ke, phi_hat) == stable, (kappa, phi, ke, phi_hat)
            assert (_closed_loop_radius(kappa, phi, ke, phi_hat) < 1.0) == stable
            accepted = design.stability_margin(kappa, 1.0, 1.0, 1.0 / ke, phi_hat) < 1.0
            if accepted:
                assert stable


def test_phi_hat_one_is_the_previous_law():
    """phi_hat = 1 gives the polynomial z^2 - (1+phi-kappa-kappa T/tau_e) z + (phi-kappa)."""
    for kappa, phi, ke in ((0.5, 0.0, 1.0), (1.0, 0.0, 1.0), (0.3, 0.8, 0.5)):
        want = np.roots([1.0, -(1.0 + phi - kappa - kappa * ke), phi - kappa])
        assert np.sort_complex(error_recursion_roots(kappa, phi, ke, 1.0)) == \
            pytest.approx(np.sort_complex(want))


def _simulate_regulation(kappa, phi, ke, phi_hat, n=400):
    """Fast-actuator plant F(k+1) = phi F + gamma u, TDC golden model regulating to 0 from F0."""
    from plant_sim.control.golden import GoldenController
    gamma, T = 100.0, 1e-3
    cfg = dict(K=[0, 0, 0, 0], force_limit_N=1e6, v_max_V=1e9, T_s=T, tau_m_s=T, tau_e_s=T / ke,
               tdc_gain_V_per_N=kappa / gamma, piston_comp_N_per_mps=0.0,
               open_loop_gain_V_per_N=0.0, open_loop_piston_V_per_mps=0.0,
               gamma_max_N_per_V=gamma, phi_hat=phi_hat, mode="tdc", **BARE_LAW)
    ctl = GoldenController(cfg)
    F, Fs = 0.0, []
    x = np.zeros(4)
    for k in range(n):
        # reference r = 0 from step 1; start with an initial force error via xm = F(0) = 0 and
        # a disturbance step at k = 5
        d = 100.0 if k >= 5 else 0.0
        _, u = ctl.step(x, F)
        F = phi * F + gamma * u + d * (1 - phi)
        Fs.append(F)
    return np.array(Fs)


@pytest.mark.parametrize("pset", ["seed", "low_leak", "authority"])
def test_config_inside_converges_outside_rejected(pset):
    cfg = design.controller_config(pset)
    d = cfg["design"]
    assert d["stability_margin"] < 1.0
    g, ke, ph = cfg["tdc_gain_V_per_N"], cfg["T_s"] / cfg["tau_e_s"], cfg["phi_hat"]
    # inside: the worst plant of the declared range (its corner, and the phi = 0 plant with the
    # declared effective gain) has its error recursion inside the unit circle and converges
    for gamma, phi in ((d["gamma_corner_N_per_V"], d["phi_corner"]), (cfg["gamma_max_N_per_V"], 0.0)):
        assert np.max(np.abs(error_recursion_roots(gamma * g, phi, ke, ph))) < 1.0
        F = _simulate_regulation(gamma * g, phi, ke, ph)
        assert abs(F[-1]) < 1e-6
    # outside: a margin below 1 is refused at configuration time ...
    with pytest.raises(design.DesignError, match="stability condition"):
        design.controller_config(pset, bhat_margin=0.95)
    # ... and that gain is indeed unstable on the corner plant: it diverges
    g_bad = g * d["bhat_margin"] / 0.95
    kappa_bad = d["gamma_corner_N_per_V"] * g_bad
    assert np.max(np.abs(error_recursion_roots(kappa_bad, d["phi_corner"], ke, ph))) > 1.0
    F = _simulate_regulation(kappa_bad, d["phi_corner"], ke, ph)
    assert np.max(np.abs(F[-50:])) > 1e3
    # the design's gain with the previous law (phi_hat = 1) would be refused whenever phi_hat < 1
    if ph < 1.0:
        with pytest.raises(design.DesignError, match="stability condition"):
            design.check_config({**cfg, "phi_hat": 1.0})


def test_phi_hat_per_set_and_model_fallback(tmp_path):
    """controller.toml [tdc.phi_hat] per set; a set not listed gets its design model's pole;
    an override wins; values outside [0, 1] are refused."""
    assert design.controller_config("seed")["phi_hat"] == 0.0
    assert design.controller_config("low_leak")["phi_hat"] == 0.6
    assert design.controller_config("authority")["phi_hat"] == 0.6
    text = design.CONTROLLER_FILE.read_text()
    f = tmp_path / "c.toml"
    f.write_text(text.replace("low_leak = 0.6", "# low_leak not listed"))
    cfg = design.controller_config("low_leak", controller_path=f)
    assert cfg["phi_hat"] == pytest.approx(cfg["design"]["phi_nom"]) and cfg["design"]["phi_hat_source"] == "model"
    cfg = design.controller_config("low_leak", phi_hat=0.3)
    assert cfg["phi_hat"] == 0.3 and cfg["design"]["stability_margin"] == pytest.approx(1 / 1.2)
    for bad in ("1.5", "-0.1", "true"):
        f.write_text(text.replace("low_leak = 0.6", f"low_leak = {bad}"))
        with pytest.raises(design.DesignError, match="phi_hat"):
            design.load_controller(f)
    with pytest.raises(design.DesignError, match="phi_hat"):
        design.check_config({**design.controller_config("seed"), "phi_hat": 1.01})


def test_piston_lead_read_and_range_checked(tmp_path):
    """[tdc].piston_lead (periods) reaches the config of every set and mode; outside [0, 1], not a
    number, or missing, it is refused."""
    assert {design.controller_config(s, mode=m)["piston_lead"] for s in ("seed", "low_leak")
            for m in ("tdc", "open_loop")} == {0.35}
    text = design.CONTROLLER_FILE.read_text()
    assert "piston_lead = 0.35 " in text
    f = tmp_path / "c.toml"
    for bad, msg in (("1.5", "piston_lead"), ("-0.1", "piston_lead"), ('"x"', "piston_lead")):
        f.write_text(text.replace("piston_lead = 0.35 ", f"piston_lead = {bad} "))
        with pytest.raises(design.DesignError, match=msg):
            design.load_controller(f)
    f.write_text(text.replace("piston_lead = 0.35 ", "# piston_lead removed "))
    with pytest.raises(design.DesignError, match=r"missing key \[tdc\].piston_lead"):
        design.load_controller(f)


@pytest.mark.parametrize("pset", ["seed", "low_leak", "authority"])
def test_monitor_threshold_stays_above_the_force_readings_noise(pset):
    """osc_du_thr_V = max(du_threshold_V, noise_sigmas x force_noise_du_V); the noise term from the
    chamber transducers' parts (two readings, Ap, g, the bracket's coefficients), computed here
    apart from design.force_noise_du_V."""
    from plant_sim.physics.params import load_params
    from plant_sim.physics.sensors import measured_noise_sd, strut_channels
    p = load_params(pset)
    cfg = design.controller_config(p)
    ctl = design.load_controller()
    T, te, ph, g = cfg["T_s"], cfg["tau_e_s"], cfg["phi_hat"], cfg["tdc_gain_V_per_N"]
    sd = [measured_noise_sd(c) for c in strut_channels(p, T) if c.name.startswith("pressure")]
    sd_du = g * p.actuator.Ap * np.sqrt(sd[0] ** 2 + sd[1] ** 2) * np.sqrt((T / te + ph) ** 2 + ph ** 2)
    assert cfg["design"]["osc_du_noise_V"] == pytest.approx(sd_du, rel=1e-12)
    assert cfg["osc_du_thr_V"] == pytest.approx(max(ctl["osc_du_thr_V"], ctl["osc_noise_sigmas"] * sd_du), rel=1e-12)
    assert cfg["osc_du_thr_V"] >= 3.0 * sd_du - 1e-12


def test_monitor_noise_sigmas_read_and_range_checked(tmp_path):
    text = design.CONTROLLER_FILE.read_text()
    assert "\nnoise_sigmas = 3.0\n" in text
    f = tmp_path / "c.toml"
    for bad in ("-1.0", "11.0", '"x"'):
        f.write_text(text.replace("\nnoise_sigmas = 3.0\n", f"\nnoise_sigmas = {bad}\n"))
        with pytest.raises(design.DesignError, match="noise_sigmas"):
            design.load_controller(f)
    f.write_text(text.replace("\nnoise_sigmas = 3.0\n", "\nnoise_sigmas = 0.0\n"))
    assert design.controller_config("seed", controller_path=f)["osc_du_thr_V"] == design.load_controller(f)["osc_du_thr_V"]


def test_check_config_rejects_bad_time_constants():
    cfg = design.controller_config("seed")
    for k, v in (("tau_e_s", 0.5e-3), ("tau_m_s", 0.5e-3), ("tdc_gain_V_per_N", -1.0)):
        with pytest.raises(design.DesignError):
            design.check_config({**cfg, k: v})


def test_config_keys_and_cli_json():
    out = subprocess.run([sys.executable, "-m", "plant_sim.control.design", "--params", "seed", "--json"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    d = json.loads(out)
    for k in design.CONFIG_KEYS + ("rho",):
        assert k in d
    assert len(d["K"]) == 4 and len(d["rho"]) == 4
    assert d["K"] == pytest.approx(design.lqr_for("seed")[0].tolist(), rel=1e-12)


def test_bad_weight_file_named(tmp_path):
    f = tmp_path / "w.toml"
    f.write_text("[weights]\nrho1 = 1.0\nrho2 = 1.0\nrho3 = 1.0\n")
    with pytest.raises(design.DesignError, match="rho4"):
        design.load_weights(f)
