"""The true plant of an uncertainty case and the TDC stability prediction for each.

A case is a point of the sweep box (plant_sim.evaluation.box); perturb() turns a case into
the true plant. The controller is NOT redesigned: it stays the nominal set's (compiled into the core).

Stability prediction (docs/control-law.md): the TDC law u(k) = u_a(k-1) + g(-phi_hat (F(k)-F(k-1))
+ dxm + (T/tau_e) e + ...) on the one-period plant F(k+1) = phi F(k) + gamma u(k - d), kappa = gamma g,
regulates with the root set of
    (z - phi)(z - 1) z^d + kappa ((phi_hat + T/tau_e) z - phi_hat) = 0,
which for d = 0 is the written condition (Jury: 0 < kappa < 2(1+phi)/(2 phi_hat + T/tau_e),
|phi - kappa phi_hat| < 1). phi_hat = 1 is the paper's (integrating-actuator) law; the design's
controller_config carries phi_hat when it has one (else 1).
gamma, phi of the TRUE plant at valve null, where the orifice has no flow-pressure slope
(kc_eff = 0, the worst case the design also takes): a = 4 beta L / V, b = 4 beta Ap kv sqrt(Ps) ksv ka / V.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from plant_sim.physics.params import Actuator, Params

NOISE_KEYS = ("noise_susp_defl", "noise_body_vel", "noise_tire_defl", "noise_wheel_vel", "noise_force")

NOMINAL = dict(index=-1, ms=None, beta_factor=1.0, volume_factor=1.0, leakage_factor=1.0,
               flow_gain_factor=1.0, supply_factor=1.0, noise_factor=1.0, bias=None, extra_delay=0,
               sensor_seed=7)


def perturb(params: Params, case: dict) -> Params:
    """The true plant of a case (frozen dataclasses replaced field by field)."""
    v, a, s = params.vehicle, params.actuator, params.sensors
    ms = case.get("ms") or v.ms
    Ps = a.Ps * case.get("supply_factor", 1.0)
    kq = a.kq * case.get("flow_gain_factor", 1.0) * math.sqrt((Ps - a.P0) / (a.Ps - a.P0))
    act = dataclasses.replace(
        a, beta=a.beta * case.get("beta_factor", 1.0), V=a.V * case.get("volume_factor", 1.0),
        leakage=a.leakage * case.get("leakage_factor", 1.0), kq=kq, Ps=Ps,
        p_relief=a.p_relief * Ps / a.Ps)
    sens = s
    nf = case.get("noise_factor", 1.0)
    changes = {k: getattr(s, k) * nf for k in NOISE_KEYS}
    if case.get("bias"):
        changes.update({k: getattr(s, k) + b for k, b in case["bias"].items()})
    sens = dataclasses.replace(s, **changes)
    return dataclasses.replace(params, vehicle=dataclasses.replace(v, ms=ms), actuator=act,
                               sensors=sens, name=f"{params.name}#case{case.get('index', -1)}")


def plant_gain(act: Actuator, T: float = 1e-3, kc_eff: float = 0.0) -> tuple[float, float]:
    """(gamma [N/V], phi) of the true actuator's one-period response at valve null."""
    kP = 4.0 * act.beta / act.V
    kv = act.kq / math.sqrt(act.Ps - act.P0)
    b = kP * act.Ap * kv * math.sqrt(act.Ps) * act.ksv * act.ka
    a = kP * (act.leakage + kc_eff)
    phi = math.exp(-a * T)
    return b * (1.0 - phi) / a, phi


def tdc_roots(kappa: float, phi: float, t_over_tau_e: float = 1.0, delay: int = 0,
              phi_hat: float = 1.0) -> np.ndarray:
    """Roots of (z - phi)(z - 1) z^d + kappa((phi_hat + T/tau_e) z - phi_hat)."""
    p = np.polymul(np.polymul([1.0, -phi], [1.0, -1.0]), [1.0] + [0.0] * delay)
    q = np.zeros(len(p))
    q[-2:] = [kappa * (phi_hat + t_over_tau_e), -kappa * phi_hat]
    return np.roots(p + q)


def written_condition(kappa: float, phi: float, t_over_tau_e: float = 1.0, phi_hat: float = 1.0) -> bool:
    """docs/control-law.md's Jury condition (no extra delay)."""
    return ((0.0 < kappa < 2.0 * (1.0 + phi) / (2.0 * phi_hat + t_over_tau_e))
            and abs(phi - kappa * phi_hat) < 1.0)


def predict(act: Actuator, g_V_per_N: float, t_over_tau_e: float = 1.0, delay: int = 0, T: float = 1e-3,
            phi_hat: float = 1.0) -> dict[str, Any]:
    gamma, phi = plant_gain(act, T)
    kappa = gamma * g_V_per_N
    rho = float(np.max(np.abs(tdc_roots(kappa, phi, t_over_tau_e, delay, phi_hat))))
    return dict(gamma_N_per_V=gamma, phi=phi, kappa=kappa, spectral_radius=rho,
                predicted_stable=rho < 1.0, phi_hat=phi_hat,
                written_condition=written_condition(kappa, phi, t_over_tau_e, phi_hat),
                margin=kappa * (2.0 * phi_hat + t_over_tau_e) / (2.0 * (1.0 + phi)))


def law(cfg: Mapping[str, Any]) -> tuple[float, float, float]:
    """(g, T/tau_e, phi_hat) of a controller_config (phi_hat = 1 where the law has none)."""
    return (float(cfg["tdc_gain_V_per_N"]), float(cfg["T_s"]) / float(cfg["tau_e_s"]),
            float(cfg.get("phi_hat", 1.0)))


def predict_cfg(act: Actuator, cfg: Mapping[str, Any], delay: int = 0) -> dict[str, Any]:
    g, te, ph = law(cfg)
    return predict(act, g, te, delay, float(cfg["T_s"]), ph)


def kappa_critical(phi: float, t_over_tau_e: float = 1.0, delay: int = 0, phi_hat: float = 1.0) -> float:
    """Smallest kappa > 0 at which the root set reaches the unit circle (bisection)."""
    lo, hi = 0.0, 4.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.max(np.abs(tdc_roots(mid, phi, t_over_tau_e, delay, phi_hat))) < 1.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
