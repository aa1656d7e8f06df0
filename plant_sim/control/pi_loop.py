"""PI force loop with feed-forward: the usual industrial alternative to the TDC force loop.

Same LQR reference as the firmware (r(k) = sat(-K x(k), +/-F_lim), K and F_lim from
plant_sim.control.design.controller_config), same measured inputs, same valve range; float, 1 kHz:

    u_ff(k) = (a_hat/b_hat) r(k) + (c_hat/b_hat) vp(k)          static inverse, the open loop's, with
    vp(k)   = vrel(k) + lead (vrel(k) - vrel(k-1))               the TDC's piston-velocity lead
    e(k)    = r(k-1) - F(k)                                      delay-aligned error: the force
                                                                 measured now against the reference
                                                                 issued one period ago (what it
                                                                 could have reached; the metric's)
    u(k)    = sat(u_ff(k) + Kp e(k) + I(k), +/-v_max)
    I(k+1)  = I(k) + Ki T e(k), frozen while u is saturated and e pushes further into the limit
              (conditional-integration anti-windup); |I| also clamped to v_max.

Tuning (`tune()`, documented in docs/evaluation.md): on the NOMINAL plant only. Gains are searched
in the dimensionless loop gains kp = gamma_hat Kp and ki = gamma_hat Ki T (gamma_hat = the design's
one-period input gain, N/V) over a grid, each candidate is kept only if the linearised discrete
loop L(z) = gamma_hat (Kp + Ki T z/(z-1)) / (z - phi_hat) has gain margin >= 6 dB and phase
margin >= 45 deg (the usual industrial margins), the survivors are driven on the nominal plant
(ISO 8608 class C, 20 m/s, sensors as configured) and the one with the smallest RMS
force-tracking error (plant_sim.sim.metrics, the HIL definition) wins; a Nelder-Mead refinement from
there keeps the margin constraints. The drives themselves are the evaluation's: `make report`
writes the result under pi_tuning in results.json, `plant-sim pi --params seed`
(plant_sim.evaluation.pi_tuning) prints it; this module does not import the evaluation.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize

from plant_sim.control import design
from plant_sim.physics.params import Params

# evaluate_many(cfg, [(kp, ki), ...]) -> the RMS tracking error of each candidate, in order
EvaluateMany = Callable[[dict[str, Any], list[tuple[float, float]]], Sequence[float]]

GM_MIN_DB = 6.0
PM_MIN_DEG = 45.0


def _sat(v: float, lim: float) -> float:
    return lim if v > lim else (-lim if v < -lim else v)


class PIForceLoop:
    """Same interface as GoldenController: .step(x_meas, force_meas) -> (r, u)."""

    def __init__(self, config: dict, kp_V_per_N: float, ki_V_per_Ns: float):
        c = config
        self.K = [float(k) for k in c["K"]]
        self.F_lim = float(c["force_limit_N"])
        self.v_max = float(c["v_max_V"])
        self.T = float(c["T_s"])
        d = c["design"]
        self.ff_gain = d["a_per_s"] / d["b_N_per_sV"]           # a_hat/b_hat, V/N
        self.ff_piston = d["c_N_per_m"] / d["b_N_per_sV"]       # c_hat/b_hat, V/(m/s)
        self.lead = float(c["piston_lead"])                      # periods (controller.toml)
        self.kp = float(kp_V_per_N)
        self.ki = float(ki_V_per_Ns)
        self.reset()

    def reset(self) -> None:
        self.I = 0.0
        self.r_prev: float | None = None
        self.vrel_prev: float | None = None
        self.saturated = False
        self.r_saturated = False

    def step(self, x: Sequence[float] | np.ndarray, force_meas: float) -> tuple[float, float]:
        x1, x2, x3, x4 = (float(v) for v in x)
        F = float(force_meas)
        K = self.K
        r_raw = -(K[0] * x1 + K[1] * x2 + K[2] * x3 + K[3] * x4)
        r = _sat(r_raw, self.F_lim)
        self.r_saturated = r != r_raw
        vrel = x2 - x4
        if self.r_prev is None or self.vrel_prev is None:   # the first step (both set together)
            self.r_prev = F
            self.vrel_prev = vrel
        e = self.r_prev - F
        u_ff = self.ff_gain * r + self.ff_piston * (vrel + self.lead * (vrel - self.vrel_prev))
        self.vrel_prev = vrel
        u_raw = u_ff + self.kp * e + self.I
        u = _sat(u_raw, self.v_max)
        self.saturated = u != u_raw
        if not (self.saturated and (u_raw - u) * e > 0.0):
            self.I = _sat(self.I + self.ki * self.T * e, self.v_max)
        self.r_prev = r
        return r, u


# ------------------------------------------------------------------------------------ margins
def loop_margins(kp_V_per_N: float, ki_V_per_Ns: float, gamma: float, phi: float, T: float,
                 n: int = 20000) -> tuple[float, float]:
    """(gain margin dB, phase margin deg) of L(z) = gamma (Kp + Ki T z/(z-1)) / (z - phi) on the
    upper unit circle (0 < w <= pi rad/sample). GM from every crossing of the negative real axis
    (Im L = 0, Re L < 0; the Nyquist point z = -1 included), PM from every |L| = 1 crossing;
    inf when there is none."""
    w = np.linspace(1e-5, math.pi, n)
    z = np.exp(1j * w)
    L = gamma * (kp_V_per_N + ki_V_per_Ns * T * z / (z - 1.0)) / (z - phi)
    gm = math.inf
    im = L.imag
    for i in np.where(np.sign(im[:-1]) != np.sign(im[1:]))[0]:
        f = im[i] / (im[i] - im[i + 1])
        re = L.real[i] + f * (L.real[i + 1] - L.real[i])
        if re < 0:
            gm = min(gm, -20.0 * math.log10(-re))
    if L.real[-1] < 0:
        gm = min(gm, -20.0 * math.log10(abs(L[-1])))
    mag = np.abs(L)
    pm = math.inf
    for i in np.where(np.sign(mag[:-1] - 1.0) != np.sign(mag[1:] - 1.0))[0]:
        pm = min(pm, 180.0 + math.degrees(float(np.angle(L[i]))))
    return gm, pm


def closed_loop_poles(kp_V_per_N: float, ki_V_per_Ns: float, gamma: float, phi: float, T: float) -> np.ndarray:
    """Roots of (z-1)(z-phi) + gamma ((Kp + Ki T) z - Kp) = 0."""
    a = kp_V_per_N * gamma
    b = ki_V_per_Ns * T * gamma
    return np.roots([1.0, -(1.0 + phi) + a + b, phi - a])


def margins_ok(kp: float, ki: float, gamma: float, phi: float, T: float) -> bool:
    if np.max(np.abs(closed_loop_poles(kp, ki, gamma, phi, T))) >= 1.0:
        return False
    gm, pm = loop_margins(kp, ki, gamma, phi, T)
    return gm >= GM_MIN_DB and pm >= PM_MIN_DEG


# ------------------------------------------------------------------------------------ tuning
def nominal_model(cfg: Mapping[str, Any]) -> tuple[float, float, float]:
    d = cfg["design"]
    return d["gamma_nom_N_per_V"], d["phi_nom"], cfg["T_s"]


def tune(params: Params | str | Path, evaluate_many: EvaluateMany, config: dict[str, Any] | None = None,
         road_spec: str = "iso8608:C:20:3:11", grid: int = 9, refine: bool = True) -> dict[str, Any]:
    """Return dict(kp_V_per_N, ki_V_per_Ns, rms_force_error, gm_db, pm_deg, candidates, method).
    evaluate_many(cfg, [(kp, ki), ...]) -> the RMS tracking error of each candidate on the nominal
    plant (on `road_spec`), in order; the evaluation passes one that drives them side by side
    (plant_sim.evaluation.run). The grid's candidates go in one call, the refinement's one at a time."""
    cfg = config or design.controller_config(params)
    gamma, phi, T = nominal_model(cfg)
    grid_pts = [(float(kpn), float(kin)) for kpn in np.linspace(0.0, 1.0, grid)
                for kin in np.linspace(0.05, 1.0, grid)
                if margins_ok(kpn / gamma, kin / (gamma * T), gamma, phi, T)]
    if not grid_pts:
        raise RuntimeError("no PI gains satisfy the margins")
    errs = evaluate_many(cfg, [(kpn / gamma, kin / (gamma * T)) for kpn, kin in grid_pts])
    tried = [(kpn, kin, float(e)) for (kpn, kin), e in zip(grid_pts, errs)]
    best = min(tried, key=lambda t: t[2])        # the first of equal minima, in grid order
    method = f"grid {grid}x{grid} (kp in [0,1], ki in [0.05,1]) under GM>={GM_MIN_DB} dB, PM>={PM_MIN_DEG} deg"
    if refine:
        def obj(v: np.ndarray) -> float:
            kpn, kin = v
            if kpn < 0 or kin <= 0:
                return 1e9
            kp, ki = kpn / gamma, kin / (gamma * T)
            if not margins_ok(kp, ki, gamma, phi, T):
                return 1e9
            e = float(evaluate_many(cfg, [(kp, ki)])[0])
            tried.append((float(kpn), float(kin), e))
            return e
        res = minimize(obj, [best[0], best[1]], method="Nelder-Mead",
                       options=dict(xatol=0.01, fatol=0.05, maxfev=25, initial_simplex=[
                           [best[0], best[1]], [best[0] + 0.06, best[1]], [best[0], best[1] + 0.06]]))
        if res.fun < best[2]:
            best = (res.x[0], res.x[1], res.fun)
        method += " + Nelder-Mead refinement (<= 25 evaluations)"
    kp, ki = best[0] / gamma, best[1] / (gamma * T)
    gm, pm = loop_margins(kp, ki, gamma, phi, T)
    return dict(kp_V_per_N=float(kp), ki_V_per_Ns=float(ki), kp_loop=float(best[0]),
                ki_loop=float(best[1]), rms_force_error=float(best[2]), gm_db=float(gm),
                pm_deg=float(pm), gamma_hat_N_per_V=float(gamma), phi_hat=float(phi),
                road=road_spec, method=method, candidates=len(tried),
                poles=[complex(p) for p in closed_loop_poles(kp, ki, gamma, phi, T)])
