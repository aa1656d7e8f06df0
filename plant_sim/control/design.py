"""Controller design: LQR main loop (paper eqs 10-13) and the discrete TDC force loop's constants.

`lqr_gain(A, B, rho, ms)` solves the paper's cross-weighted index
    J = E[zs''^2 + sum rho_i x_i^2] = E[x'Qx + 2 x'M fa + r fa^2],
    Q = A[1]'A[1] + diag(rho), M = A[1]'/ms, r = 1/ms^2,
with `scipy.linalg.solve_continuous_are(A, B, Q, R, s=M)`, K = r^-1 (B'P + M'), fa* = -K x.

`controller_config(params)` returns the float, SI configuration shared by the golden model
(`plant_sim.control.golden`) and the fixed-point header (`plant_sim.control.header.write_header`); its keys are a
contract with the firmware (docs/control-law.md). It refuses (DesignError) a configuration that
violates the discrete stability condition of docs/control-law.md.

CLI:  python -m plant_sim.control.design --params seed --json [--header PATH] [--explain]
"""
from __future__ import annotations

import json
import math
import sys
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla

from plant_sim import console
from plant_sim.control import header
from plant_sim.control.header import VREL_SCALE, X_SCALE
from plant_sim.paths import TUNING_DIR
from plant_sim.physics import actuator as hyd
from plant_sim.physics.actuator import ActuatorLike
from plant_sim.physics.params import Actuator, Params, Vehicle, load_params
from plant_sim.physics.quarter_car import linear_model
from plant_sim.physics.sensors import measured_noise_sd, strut_channels
WEIGHTS_FILE = TUNING_DIR / "lqr_weights.toml"
CONTROLLER_FILE = TUNING_DIR / "controller.toml"

X3_SCALE = X_SCALE[2]       # m per count of the tyre deflection (the core's x3 count)
CONFIG_KEYS = (
    "K", "force_limit_N", "v_max_V", "T_s", "tau_m_s", "tau_e_s", "tdc_gain_V_per_N",
    "piston_comp_N_per_mps", "open_loop_gain_V_per_N", "open_loop_piston_V_per_mps",
    "gamma_max_N_per_V", "phi_hat", "piston_lead", "osc_du_thr_V", "osc_swing", "osc_trip", "osc_window", "osc_shift",
    "osc_max_level", "mode",
    "sched_enabled", "sched_leak_mps_per_N", "sched_slow_mps", "sched_fast_mps", "sched_shift",
    "sched_off_share", "sched_on_share", "sched_dwell_periods", "sched_step_m", "sched_wheel_innov_q16",
    "sched_settle_periods", "sched_zero_shift", "sched_cue_rough_q16", "sched_cue_rough_shift",
    "sched_step_dwell_periods", "sched_contact_innov_q16", "sched_contact_dwell_periods",
    "sched_step_zero_periods", "bypass_close_periods",
)
# controller.toml [monitor] key -> controller_config key, and its range (ecu_init checks the same)
MONITOR_KEYS = {"du_threshold_V": ("osc_du_thr_V", 1e-3, 10.0), "swing_level": ("osc_swing", 0.05, 1.0),
                "trip_share": ("osc_trip", 1e-9, 1.0 - 1e-9),
                "window_periods": ("osc_window", 1, 64), "filter_shift": ("osc_shift", 1, 10),
                "max_halvings": ("osc_max_level", 0, 8)}
MONITOR_INT = ("osc_window", "osc_shift", "osc_max_level")
# controller.toml [scheduler.<set>] key -> (range); ratios are of the valve's capacity velocity
SCHED_KEYS = {"slow_ratio": (0.05, 5.0), "fast_ratio": (0.05, 5.0), "filter_shift": (1, 12),
              "off_share": (1e-6, 1.0 - 1e-6), "on_share": (0.0, 1.0 - 1e-6), "dwell_s": (0.0, 60.0),
              "step_rate_mps": (0.5, 1000.0), "wheel_innovation_mps2": (0.0, 1000.0),
              "settle_s": (0.0, 10.0), "force_zero_shift": (0, 12),
              "cue_roughness_mps2": (0.0, 1000.0), "cue_roughness_shift": (1, 10), "step_dwell_s": (0.0, 60.0),
              "contact_innovation_mps2": (0.0, 1000.0), "contact_dwell_s": (0.0, 60.0),
              "step_zero_s": (0.0, 60.0)}
# [scheduler.<set>] keys that may be left out, and the value then used. No road-step detector:
# 1000 m/s is 1 m of tyre deflection per period, beyond x3's +-32.8 mm count range; no wheel
# cue (0) and no settling periods; the wheel cue on every road (no roughness gate) and a wheel-cue
# step passive for the whole dwell (step_dwell_s: dwell_s, filled in by _load_scheduler).
SCHED_OPTIONAL = {"step_rate_mps": 1000.0, "wheel_innovation_mps2": 0.0, "settle_s": 0.0,
                  "force_zero_shift": 0, "cue_roughness_mps2": 0.0, "cue_roughness_shift": 1,
                  "contact_innovation_mps2": 0.0, "step_zero_s": 0.0}
SCHED_INT = ("filter_shift", "force_zero_shift", "cue_roughness_shift")
MODES = ("tdc", "open_loop")


class DesignError(ValueError):
    """A weight/tuning file or a configuration is unusable (named key, violated condition)."""


# --------------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------------
def load(params: Params | str | Path) -> Params:
    """Accept a Params object, a set name or a TOML path."""
    return load_params(params) if isinstance(params, (str, Path)) else params


def _get(obj: ActuatorLike | Vehicle, key: str) -> float:
    return obj[key] if isinstance(obj, dict) else getattr(obj, key)


def actuator_linear(act: ActuatorLike, kc_factor: float = 1.0, stiffness_factor: float = 1.0,
                    flow_gain_factor: float = 1.0) -> dict[str, float]:
    """Linearised force dynamics dF/dt = -a F + b u - c vrel (docs/control-law.md), with the
    documented V/(4 beta) compressibility; the factors scale kc, 4 beta/V and kq."""
    beta, V, L, kc, kq = (float(_get(act, k)) for k in ("beta", "V", "leakage", "kc", "kq"))
    Ap, ka, ksv, kas = (float(_get(act, k)) for k in ("Ap", "ka", "ksv", "kas"))
    s = 4.0 * beta / V * stiffness_factor
    a = s * (kc * kc_factor + L)
    b = s * Ap * kq * flow_gain_factor * ksv * ka
    c = s * Ap * Ap * kas
    return dict(a=a, b=b, c=c, gain_static=b / a)


def one_period_gain(a: float, b: float, T: float) -> tuple[float, float]:
    """ZOH one-period input gain gamma = b (1 - exp(-aT)) / a [N/V] and phi = exp(-aT)."""
    phi = math.exp(-a * T)
    return b * (1.0 - phi) / a, phi


# --------------------------------------------------------------------------------------------
# LQR
# --------------------------------------------------------------------------------------------
def load_weights(path: str | Path = WEIGHTS_FILE) -> list[float]:
    d = tomllib.loads(Path(path).read_text())
    try:
        w = d["weights"]
        rho = [float(w[f"rho{i}"]) for i in range(1, 5)]
    except KeyError as e:
        raise DesignError(f"{path}: missing key {e.args[0]!r}") from None
    except (TypeError, ValueError):
        raise DesignError(f"{path}: non-numeric weight") from None
    if any(r < 0 or not math.isfinite(r) for r in rho):
        raise DesignError(f"{path}: weights must be finite and >= 0, got {rho}")
    return rho


def lqr_matrices(A: np.ndarray, B: np.ndarray, rho: Sequence[float],
                 ms: float) -> tuple[np.ndarray, np.ndarray, float]:
    A1 = A[1:2, :]
    Q = A1.T @ A1 + np.diag(rho)
    M = A1.T / ms
    r = 1.0 / ms ** 2
    return Q, M, r


def lqr_gain(A: np.ndarray, B: np.ndarray, rho: Sequence[float], ms: float) -> tuple[np.ndarray, np.ndarray]:
    """K (1x4 array) for fa* = -K x, and the Riccati solution P."""
    Q, M, r = lqr_matrices(A, B, rho, ms)
    P = sla.solve_continuous_are(A, B, Q, np.array([[r]]), s=M)
    K = (B.T @ P + M.T) / r
    return K.ravel(), P


def lqr_for(params: Params | str | Path,
            weights_path: str | Path = WEIGHTS_FILE) -> tuple[np.ndarray, list[float]]:
    p = load(params)
    A, B, _ = _abl(p.vehicle)
    rho = load_weights(weights_path)
    K, _ = lqr_gain(A, B, rho, float(_get(p.vehicle, "ms")))
    return K, rho


def _abl(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A, B, L = (np.asarray(m, float) for m in linear_model(vehicle))
    return A, B.reshape(4, 1), L.reshape(4, 1)


def lyapunov_rms(A: np.ndarray, B: np.ndarray, L: np.ndarray, K: npt.ArrayLike,
                 intensity: float = 1.0) -> np.ndarray:
    """Stationary RMS of [zs'', zs-zu, zu-zr, fa] under white road velocity of the given
    two-sided intensity (m^2/s^2 per Hz... any scale: ratios are what the design uses)."""
    K2 = np.atleast_2d(K)
    Acl = A - B @ K2
    ms_inv = B[1, 0]
    C = np.vstack([A[1:2, :] - ms_inv * K2, [[1, 0, 0, 0]], [[0, 0, 1, 0]], -K2])
    X = sla.solve_continuous_lyapunov(Acl, -intensity * (L @ L.T))
    return np.sqrt(np.maximum(np.diag(C @ X @ C.T), 0.0))


# --------------------------------------------------------------------------------------------
# force loop
# --------------------------------------------------------------------------------------------
def load_controller(path: str | Path = CONTROLLER_FILE) -> dict[str, Any]:
    d = tomllib.loads(Path(path).read_text())
    req = {"loop": ("T_s", "tau_m_s", "tau_e_s"), "tdc": ("bhat_margin", "piston_comp", "piston_lead"),
           "range": ("kc_factor_min", "stiffness_factor_max")}
    out: dict[str, Any] = {"mode": d.get("mode", "tdc")}
    for sect, keys in req.items():
        for k in keys:
            try:
                out[k] = d[sect][k]
            except KeyError:
                raise DesignError(f"{path}: missing key [{sect}].{k}") from None
    for k, v in out.items():
        if k in ("mode", "piston_comp", "phi_hat_by_set"):
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise DesignError(f"{path}: key {k} must be a number, got {v!r}")
        out[k] = float(v)
    if not isinstance(out["piston_comp"], bool):
        raise DesignError(f"{path}: key [tdc].piston_comp must be true/false")
    if not 0.0 <= out["piston_lead"] <= 1.0:
        raise DesignError(f"{path}: key [tdc].piston_lead must be in [0, 1] (periods), got {out['piston_lead']!r}")
    if out["mode"] not in MODES:
        raise DesignError(f"{path}: mode must be one of {MODES}, got {out['mode']!r}")
    ph = d["tdc"].get("phi_hat", {})
    if not isinstance(ph, dict):
        raise DesignError(f"{path}: [tdc.phi_hat] must be a table of <parameter set> = value")
    for k, v in ph.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
            raise DesignError(f"{path}: [tdc.phi_hat].{k} must be a number in [0, 1], got {v!r}")
    out["phi_hat_by_set"] = {k: float(v) for k, v in ph.items()}
    out["scheduler_by_set"] = _load_scheduler(path, d.get("scheduler", {}))
    mon = d.get("monitor")
    if not isinstance(mon, dict):
        raise DesignError(f"{path}: missing table [monitor] (oscillation monitor)")
    for key, (name, lo, hi) in MONITOR_KEYS.items():
        out[name] = _ranged(path, f"[monitor].{key}", mon.get(key), lo, hi, name in MONITOR_INT)
    out["osc_noise_sigmas"] = _ranged(path, "[monitor].noise_sigmas", mon.get("noise_sigmas"), 0.0, 10.0, False)
    return out


def force_noise_du_V(p: Params, g: float, T: float, tau_e: float, phi_hat: float) -> float:
    """sd of the valve-voltage increment that the force reading's noise alone makes, white-noise
    approximation: F = Ap (pA - pB) from the two chamber transducers (each reading's noise about
    the true value, physics.sensors.measured_noise_sd) enters the TDC bracket as
    -(T/tau_e + phi_hat) F(k) + phi_hat F(k-1), times g."""
    ch = {c.name: c for c in strut_channels(p, T)}
    sd_f = p.actuator.Ap * math.hypot(measured_noise_sd(ch["pressure_a"]), measured_noise_sd(ch["pressure_b"]))
    return g * sd_f * math.hypot(T / tau_e + phi_hat, phi_hat)


def _ranged(path: str | Path, where: str, v: Any, lo: float, hi: float, integral: bool) -> float:
    """A controller.toml number within [lo, hi] (an integer where `integral`), else DesignError."""
    if (isinstance(v, bool) or not isinstance(v, int if integral else (int, float))
            or not lo <= v <= hi):
        raise DesignError(f"{path}: {where} must be {'an integer' if integral else 'a number'} "
                          f"in [{lo}, {hi}], got {v!r}")
    return int(v) if integral else float(v)


def _load_scheduler(path: str | Path, sch: Any) -> dict[str, dict[str, float]]:
    """[scheduler.<set>] tables: enabled = true/false plus SCHED_KEYS (required when enabled, but
    SCHED_OPTIONAL)."""
    if not isinstance(sch, dict):
        raise DesignError(f"{path}: [scheduler] must be a table of [scheduler.<parameter set>]")
    out: dict[str, dict[str, float]] = {}
    for name, t in sch.items():
        if not isinstance(t, dict) or not isinstance(t.get("enabled"), bool):
            raise DesignError(f"{path}: [scheduler.{name}] needs enabled = true/false")
        e: dict[str, float] = {"enabled": t["enabled"]}
        for key, (lo, hi) in SCHED_KEYS.items():
            e[key] = _ranged(path, f"[scheduler.{name}].{key}",
                             t.get(key, t.get("dwell_s") if key in ("step_dwell_s", "contact_dwell_s")
                                   else SCHED_OPTIONAL.get(key)),
                             lo, hi, key in SCHED_INT)
        if not e["on_share"] < e["off_share"]:
            raise DesignError(f"{path}: [scheduler.{name}] needs on_share < off_share (hysteresis)")
        for key in ("step_dwell_s", "contact_dwell_s"):
            if not e[key] <= e["dwell_s"]:
                raise DesignError(f"{path}: [scheduler.{name}] needs {key} <= dwell_s, got "
                                  f"{e[key]!r} > {e['dwell_s']!r}")
        if not e["step_zero_s"] <= e["step_dwell_s"]:
            raise DesignError(f"{path}: [scheduler.{name}] needs step_zero_s <= step_dwell_s, got "
                              f"{e['step_zero_s']!r} > {e['step_dwell_s']!r}")
        unknown = set(t) - set(SCHED_KEYS) - {"enabled"}
        if unknown:
            raise DesignError(f"{path}: unknown key(s) [scheduler.{name}].{sorted(unknown)}")
        out[name] = e
    return out


def scheduler_for(name: str, act: Actuator, ctl: Mapping[str, Any], T: float,
                  wheel_lsb: float) -> dict[str, float]:
    """Scheduler config keys for a parameter set (docs/control-law.md, "Mode scheduler"): the flow
    demand law of plant_sim.physics.actuator in piston-velocity units, thresholds = ratio x the valve's
    capacity velocity. A set without a [scheduler.<set>] table runs active all the time.
    wheel_lsb: the wheel accelerometer's LSB (m/s^2), the unit of the estimator's innovation."""
    t = ctl.get("scheduler_by_set", {}).get(name)
    if t is None:
        t = {"enabled": False, "slow_ratio": 1.0, "fast_ratio": 1.0, "filter_shift": 1,
             "off_share": 0.5, "on_share": 0.0, "dwell_s": 0.0, "step_dwell_s": 0.0,
             "contact_dwell_s": 0.0, **SCHED_OPTIONAL}
    v_cap = hyd.capacity_velocity(act)
    # thresholds on the measured vrel's grid (whole vcounts, as the core holds them)
    grid = lambda v: round(v / VREL_SCALE) * VREL_SCALE
    return {
        "sched_enabled": bool(t["enabled"]),
        "sched_leak_mps_per_N": hyd.leakage_velocity_per_force(act),
        "sched_slow_mps": grid(t["slow_ratio"] * v_cap),
        "sched_fast_mps": grid(t["fast_ratio"] * v_cap),
        "sched_shift": int(t["filter_shift"]),
        "sched_off_share": t["off_share"],
        "sched_on_share": t["on_share"],
        "sched_dwell_periods": int(round(t["dwell_s"] / T)),
        # a road step: the tyre deflection's change in one period, on its grid (whole counts)
        "sched_step_m": round(t["step_rate_mps"] * T / X3_SCALE) * X3_SCALE,
        # the wheel cue in the estimator's unit: Q16.16 wheel-accel counts (est.c's innovation)
        "sched_wheel_innov_q16": int(round(t["wheel_innovation_mps2"] / wheel_lsb * 65536.0)),
        "sched_settle_periods": int(round(t["settle_s"] / T)),
        "sched_zero_shift": int(t["force_zero_shift"]),
        # the wheel cue's roughness gate: the filtered |innovation| in the same unit (0 = no gate)
        "sched_cue_rough_q16": int(round(t["cue_roughness_mps2"] / wheel_lsb * 65536.0)),
        "sched_cue_rough_shift": int(t["cue_roughness_shift"]),
        "sched_step_dwell_periods": int(round(t["step_dwell_s"] / T)),
        "sched_contact_innov_q16": int(round(t["contact_innovation_mps2"] / wheel_lsb * 65536.0)),
        "sched_contact_dwell_periods": int(round(t["contact_dwell_s"] / T)),
        "sched_step_zero_periods": int(round(t["step_zero_s"] / T)),
    }


def phi_hat_for(name: str, ctl: Mapping[str, Any], phi_model: float) -> float:
    """The TDC's one-period pole estimate for a parameter set: controller.toml [tdc.phi_hat].<set>
    when listed, else the design model's own pole phi = exp(-a T) (the exact one-period inverse of
    the linearised actuator), clipped to [0, 1]."""
    by_set = ctl.get("phi_hat_by_set", {})
    if name in by_set:
        return by_set[name]
    return min(1.0, max(0.0, float(phi_model)))


def flow_gain_factor_max(act: ActuatorLike) -> float:
    """Largest orifice flow gain relative to the printed kq (linearised at P0): the orifice law
    q = kv xv sqrt(Ps - sgn(xv) Pl), kv = kq/sqrt(Ps - P0), with |Pl| up to the relief setting."""
    Ps, P0 = float(_get(act, "Ps")), float(_get(act, "P0"))
    p_max = float(_get(act, "p_relief")) if _has(act, "p_relief") else Ps
    return math.sqrt((Ps + p_max) / (Ps - P0))


def _has(obj: ActuatorLike, key: str) -> bool:
    return (key in obj) if isinstance(obj, dict) else hasattr(obj, key)


def gamma_max(act: ActuatorLike, T: float, rng: Mapping[str, float]) -> tuple[float, float, float]:
    """Declared worst effective one-period plant gain over the documented range (controller.toml
    [range]), the number the firmware's check gamma_max*g*(2*phi_hat+T/tau_e) < 2 uses.

    Jury's condition for a first-order plant (phi, gamma) is gamma*g*(2*phi_hat+T/tau_e) < 2*(1+phi),
    i.e. [gamma/(1+phi)]*g*(2*phi_hat+T/tau_e) < 2: the effective gain is gamma/(1+phi) = (b/a) tanh(aT/2)
    (= gamma when phi ~ 0, the fast seed actuator). It grows with b (kq, 4beta/V) and shrinks with
    a (kc, leakage), so the worst case is the corner kc = kc_factor_min*kc, 4beta/V and kq at
    their maxima. Returns (gamma_eff_max, gamma_at_corner, phi_at_corner)."""
    lin = actuator_linear(act, kc_factor=rng["kc_factor_min"],
                          stiffness_factor=rng["stiffness_factor_max"],
                          flow_gain_factor=flow_gain_factor_max(act))
    gam, phi = one_period_gain(lin["a"], lin["b"], T)
    return gam / (1.0 + phi), gam, phi


def stability_margin(gamma: float, g: float, T: float, tau_e: float, phi_hat: float) -> float:
    """gamma g (2 phi_hat + T/tau_e) / 2: the condition of docs/control-law.md holds iff this is < 1
    (gamma = the effective gain gamma/(1+phi), i.e. gamma_max for the declared range)."""
    return gamma * g * (2.0 * phi_hat + T / tau_e) / 2.0


def check_config(cfg: Mapping[str, Any]) -> float:
    """Raise DesignError unless cfg satisfies the discrete stability condition (the same check
    the firmware makes at configuration time)."""
    T, tm, te = cfg["T_s"], cfg["tau_m_s"], cfg["tau_e_s"]
    if not (T > 0 and tm > 0 and te > 0):
        raise DesignError("T_s, tau_m_s, tau_e_s must be > 0")
    if not (T / tm <= 1.0 + 1e-12):
        raise DesignError(f"T/tau_m = {T / tm:.3g} > 1 (reference model unstable/overshooting)")
    if not (T / te <= 1.0 + 1e-12):
        raise DesignError(f"T/tau_e = {T / te:.3g} > 1")
    g = cfg["tdc_gain_V_per_N"]
    if not g > 0:
        raise DesignError("tdc_gain_V_per_N must be > 0")
    ph = cfg["phi_hat"]
    if isinstance(ph, bool) or not isinstance(ph, (int, float)) or not 0.0 <= ph <= 1.0:
        raise DesignError(f"phi_hat = {ph!r} must be in [0, 1]")
    m = stability_margin(cfg["gamma_max_N_per_V"], g, T, te, ph)
    if not m < 1.0:
        raise DesignError(f"TDC stability condition violated: gamma_max*g*(2*phi_hat+T/tau_e) = "
                          f"{2 * m:.4g} >= 2 (gamma_max = {cfg['gamma_max_N_per_V']:.4g} N/V, "
                          f"g = {g:.4g} V/N, phi_hat = {ph:.3g}, T/tau_e = {T / te:.3g})")
    if cfg["mode"] not in MODES:
        raise DesignError(f"mode must be one of {MODES}")
    return m


def force_limit(act: ActuatorLike) -> float:
    """N, the LQR reference's limit: the linearised actuator's static force at +-v_max (held
    against kc + leakage), or the supply pressure on the piston, whichever is smaller."""
    lin = actuator_linear(act)
    return min(float(_get(act, "v_max")) * lin["b"] / lin["a"], float(_get(act, "Ps")) * float(_get(act, "Ap")))


def controller_config(params: Params | str | Path, mode: str | None = None,
                      weights_path: str | Path = WEIGHTS_FILE,
                      controller_path: str | Path = CONTROLLER_FILE, **override: float) -> dict[str, Any]:
    """Float SI configuration for the golden model and the header (keys: CONFIG_KEYS, plus
    informational extras prefixed by nothing the firmware needs: 'params', 'rho', 'design')."""
    p = load(params)
    act = p.actuator
    ctl = load_controller(controller_path)
    ctl.update({k: v for k, v in override.items() if k in ctl})
    T, tau_m, tau_e = ctl["T_s"], ctl["tau_m_s"], ctl["tau_e_s"]
    K, rho = lqr_for(p, weights_path)
    lin = actuator_linear(act)
    a, b, c = lin["a"], lin["b"], lin["c"]
    gam_nom, phi_nom = one_period_gain(a, b, T)
    name = str(getattr(p, "name", "?"))
    phi_hat = float(override["phi_hat"]) if "phi_hat" in override else phi_hat_for(name, ctl, phi_nom)
    gmax, gam_corner, phi_corner = gamma_max(act, T, ctl)
    b_min = gmax * (2.0 * phi_hat + T / tau_e) / (2.0 * T)   # B_hat bound from the condition
    b_hat = ctl["bhat_margin"] * b_min
    g = 1.0 / (b_hat * T)
    # Piston-velocity compensation: the one-step-exact value is c_hat*T*B_hat/b_hat (see
    # docs/control-law.md, "Piston-velocity compensation"), i.e. g*cT_hat = c_hat/b_hat volts per
    # m/s, the same coefficient the open-loop inverse uses.
    cT_hat = c * T * b_hat / b if ctl["piston_comp"] else 0.0
    v_max = float(_get(act, "v_max"))
    f_lim = force_limit(act)
    # the monitor's |du| threshold stays above the force reading's own noise (noise_sigmas sd)
    du_noise = force_noise_du_V(p, g, T, tau_e, phi_hat)
    monitor = {name: ctl[name] for name, _, _ in MONITOR_KEYS.values()}
    monitor["osc_du_thr_V"] = max(ctl["osc_du_thr_V"], ctl["osc_noise_sigmas"] * du_noise)
    cfg = {
        "K": [float(k) for k in K],
        "force_limit_N": float(f_lim),
        "v_max_V": v_max,
        "T_s": T,
        "tau_m_s": tau_m,
        "tau_e_s": tau_e,
        "tdc_gain_V_per_N": g,
        "piston_comp_N_per_mps": cT_hat,
        "open_loop_gain_V_per_N": a / b,
        "open_loop_piston_V_per_mps": (c / b) if ctl["piston_comp"] else 0.0,
        "gamma_max_N_per_V": gmax,
        "phi_hat": phi_hat,
        "piston_lead": ctl["piston_lead"],
        **monitor,
        "mode": mode or ctl["mode"],
        **scheduler_for(name, act, ctl, T, p.strut_sensors.wheel_accel_lsb),
        # every activation holds the valve at the flow-follow voltage until the bypass is shut
        "bypass_close_periods": math.ceil(p.bypass.close_time / T - 1e-9),
        # informational (not needed by the firmware)
        "params": name,
        "rho": rho,
        "design": {"a_per_s": a, "b_N_per_sV": b, "c_N_per_m": c, "phi_nom": phi_nom,
                   "gamma_nom_N_per_V": gam_nom, "B_hat_N_per_sV": b_hat, "B_min_N_per_sV": b_min,
                   "gamma_corner_N_per_V": gam_corner, "phi_corner": phi_corner,
                   "bhat_margin": ctl["bhat_margin"], "kappa_nom": gam_nom * g,
                   "phi_hat_source": ("controller.toml" if "phi_hat" not in override
                                      and name in ctl["phi_hat_by_set"] else
                                      "override" if "phi_hat" in override else "model"),
                   "stability_margin": stability_margin(gmax, g, T, tau_e, phi_hat),
                   "osc_du_noise_V": du_noise, "osc_du_floor_V": ctl["osc_du_thr_V"]},
    }
    check_config(cfg)
    return cfg


# --------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------
def write_header(cfg: Mapping[str, Any], path: str | Path) -> None:
    header.write_header(cfg, path)


def explain(p: Params, cfg: Mapping[str, Any]) -> str:
    A, B, L = _abl(p.vehicle)
    K = np.array(cfg["K"])
    pas = lyapunov_rms(A, B, L, np.zeros(4))
    act = lyapunov_rms(A, B, L, K)
    d = cfg["design"]
    lines = [
        f"params={cfg['params']}  rho={cfg['rho']}",
        f"K = {np.round(K, 2).tolist()}  (fa* = -K x, SI)",
        "white road velocity (Lyapunov), active/passive RMS: "
        f"accel {act[0] / pas[0]:.3f}, travel {act[1] / pas[1]:.3f}, tyre {act[2] / pas[2]:.3f}",
        f"actuator: a={d['a_per_s']:.4g} 1/s  b={d['b_N_per_sV']:.4g} N/(s V)  c={d['c_N_per_m']:.4g} "
        f"N/m  phi={d['phi_nom']:.3g}  gamma_nom={d['gamma_nom_N_per_V']:.4g} N/V",
        f"gamma_max(eff)={cfg['gamma_max_N_per_V']:.4g} N/V (corner gamma={d['gamma_corner_N_per_V']:.4g}, "
        f"phi={d['phi_corner']:.3g})  B_min={d['B_min_N_per_sV']:.4g}  "
        f"B_hat={d['B_hat_N_per_sV']:.4g} (x{d['bhat_margin']})  kappa_nom={d['kappa_nom']:.3f}",
        f"phi_hat={cfg['phi_hat']:.4g} ({d['phi_hat_source']})  "
        f"condition gamma_max*g*(2*phi_hat+T/tau_e)/2={d['stability_margin']:.3f} (<1)",
        f"F_lim={cfg['force_limit_N']:.1f} N  open loop a/b={cfg['open_loop_gain_V_per_N']:.4g} V/N, "
        f"c/b={cfg['open_loop_piston_V_per_mps']:.4g} V/(m/s); TDC piston comp "
        f"{cfg['piston_comp_N_per_mps']:.4g} N/(m/s)",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim design", description=__doc__.split("\n")[0])
    ap.add_argument("--params", default="seed", help="parameter set name or TOML path")
    ap.add_argument("--weights", default=str(WEIGHTS_FILE))
    ap.add_argument("--controller", default=str(CONTROLLER_FILE))
    ap.add_argument("--mode", choices=MODES)
    ap.add_argument("--json", action="store_true", help="print K, rho and the controller config")
    ap.add_argument("--header", metavar="PATH", help="write the fixed-point header (plant_sim.control.header)")
    ap.add_argument("--explain", action="store_true", help="print the design numbers")
    a = ap.parse_args(argv)
    try:
        p = load(a.params)
        cfg = controller_config(p, mode=a.mode, weights_path=a.weights, controller_path=a.controller)
        if a.json or not (a.header or a.explain):
            print(json.dumps(cfg, indent=2))
        if a.explain:
            print(explain(p, cfg), file=sys.stderr if a.json else sys.stdout)
        if a.header:
            write_header(cfg, a.header)
    except (DesignError, ValueError, OSError) as e:   # ParamsError, HeaderError are ValueErrors
        print(f"design: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
