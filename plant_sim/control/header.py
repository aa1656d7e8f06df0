"""Fixed-point controller header for the firmware core (firmware/generated/ctl_config.h).

`write_header(config, path)` converts the design's float SI `controller_config(params)` dict
(plant_sim.control.design) into the integer `ecu_config_t` of firmware/core/ecu.h and writes it as a
C initialiser `CTL_CONFIG_INIT`. `to_fixed(config)` returns the same integers as a dict (tests).

Formats (see firmware/core/fxp.h and ecu.h):
  LQR gains      N per CAN count, Q(31-k_frac).k_frac, k_frac = largest in 16..30 that fits.
                 The LQR multiplies raw counts: K_count = K_SI * scale (the core's count of x_i, state_counts.toml).
  forces         Q16.16 N           voltages  Q16.16 mV (v_max as integer mV)
  T/tau, phi_hat Q2.30 (1.0 = 2^30)     osc_trip Q2.30; osc_du_thr Q16.16 mV
  vrel           counts of 1e-4 m/s (x2c - 2*x4c); cT_hat in Q16.16 N per vcount,
                 c_hat/b_hat in Q16.16 mV per vcount
  gamma_max      Q16.16 N/V         g = 1/(B_hat T) in Q16.16 mV/N

Supervisor values are not part of the design dict: qual_s and ramp_V_per_s come from
plant_sim/control/tuning/supervisor.toml (plant_sim.control.supervisor), overridable with those keys. Plausibility limits are not configuration: the core checks the DBC's signal
minimum/maximum (cantools' generated *_is_in_range).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from plant_sim.control import supervisor
from plant_sim.control.est_header import c_fields
from plant_sim.control.est_header import to_fixed as est_to_fixed
from plant_sim.control.estimator import estimator_design
from plant_sim.control.sens_monitor import to_fixed as sens_to_fixed
from plant_sim.physics.params import load_params
from plant_sim.physics.sensors import state_counts


class HeaderError(ValueError):
    """The config cannot be represented in the core's fixed-point ranges."""


# The LQR multiplies the core's state counts (state_counts.toml, its one owner; x4 = 2 x2 checked
# there for vrel = x2c - 2 x4c)
X_SCALE = tuple(state_counts()[k] for k in ("x1", "x2", "x3", "x4"))
VREL_SCALE = X_SCALE[1]     # m/s per vcount: the core's vrel = x2c - 2 x4c counts of the body scale
Q16 = 1 << 16
Q30 = 1 << 30
INT32_MAX = (1 << 31) - 1
T_FIXED = 1e-3              # the core's period (ECU_STEP_PERIOD_US)

_SUPERVISOR = supervisor.load()
DEFAULTS = {
    "qual_s": _SUPERVISOR.qual_s,
    "ramp_V_per_s": _SUPERVISOR.ramp_V_per_s,
    # a config without the mode scheduler (hand-made test laws): scheduler off, fields in range
    "sched_enabled": False, "sched_leak_mps_per_N": 0.0, "sched_slow_mps": 1.0,
    "sched_fast_mps": 1.0, "sched_shift": 1, "sched_off_share": 0.5, "sched_on_share": 0.0,
    "sched_dwell_periods": 0, "bypass_close_periods": 0,
    "sched_step_m": 1.0,                     # no road step: beyond x3's count range
    "sched_wheel_innov_q16": 0, "sched_settle_periods": 0, "sched_zero_shift": 0,
    "sched_cue_rough_q16": 0, "sched_cue_rough_shift": 1,   # no gate; sched_step_dwell_periods: the dwell
    "sched_contact_innov_q16": 0,            # no re-contact end; sched_contact_dwell_periods: the dwell
    "sched_step_zero_periods": 0,            # the follow right after a road step's trip
}
MODES = {"tdc": "ECU_MODE_TDC", "open_loop": "ECU_MODE_OPEN_LOOP"}
# ecu_config_t's groups (firmware/core/ecu.h), each with its fields in declaration order
GROUPS = {
    "lqr": ("k_n_per_count", "k_frac", "force_limit_n"),
    "valve": ("v_max_mv", "mode"),
    "tdc": ("t_over_tau_m", "t_over_tau_e", "g_mv_per_n", "ct_n_per_vcount", "gamma_max_n_per_v",
            "phi_hat", "piston_lead"),
    "monitor": ("osc_du_thr_mv", "osc_swing_mv", "osc_trip", "osc_window", "osc_shift", "osc_max_level"),
    "sched": ("sched_enabled", "sched_leak_vc_per_n", "sched_slow_vc", "sched_fast_vc", "sched_shift",
              "sched_off_share", "sched_on_share", "sched_dwell", "sched_step_tc", "sched_wheel_innov", "sched_settle", "sched_zero_shift",
              "sched_cue_rough", "sched_cue_shift", "sched_step_age", "sched_contact_innov",
              "sched_contact_age", "sched_step_zero_age", "bypass_close_periods"),
    "open_loop": ("ol_gain_mv_per_n", "ol_piston_mv_per_vcount"),
    "supervisor": ("qual_us", "ramp_mv_per_step"),
}


def _q(value: float, one: float, name: str, lo: int = -(1 << 31), hi: int = INT32_MAX) -> int:
    v = int(round(float(value) * one))
    if not (lo <= v <= hi):
        raise HeaderError(f"{name} = {value!r} does not fit its fixed-point range")
    return v


def _k_frac(k_counts: Sequence[float]) -> int:
    m = max(abs(k) for k in k_counts)
    for frac in range(30, 15, -1):
        if round(m * (1 << frac)) <= INT32_MAX:
            return frac
    raise HeaderError(f"LQR gain {m:.4g} N/count too large for Q15.16")


def to_fixed(config: Mapping[str, Any]) -> dict[str, Any]:
    c = {**DEFAULTS, **config}
    T = float(c["T_s"])
    if abs(T - T_FIXED) > 1e-12:
        raise HeaderError(f"T_s = {T} but the core runs at a fixed 1 ms period")
    if c["mode"] not in MODES:
        raise HeaderError(f"mode must be one of {tuple(MODES)}, got {c['mode']!r}")
    k_counts = [float(k) * s for k, s in zip(c["K"], X_SCALE)]
    if len(k_counts) != 4:
        raise HeaderError("K must have 4 entries")
    frac = _k_frac(k_counts)
    # a road step restarts the dwell at this age; the step's 0 V window counts from it
    step_age = int(c["sched_dwell_periods"]) - int(c.get("sched_step_dwell_periods", c["sched_dwell_periods"]))
    out = {
        "k_n_per_count": [_q(k, 1 << frac, "K") for k in k_counts],
        "k_frac": frac,
        "force_limit_n": _q(c["force_limit_N"], Q16, "force_limit_N", 1, 32767 * Q16),
        "v_max_mv": _q(c["v_max_V"], 1000, "v_max_V", 1, 10000),
        "mode": MODES[c["mode"]],
        "t_over_tau_m": _q(T / float(c["tau_m_s"]), Q30, "T/tau_m", 1, Q30),
        "t_over_tau_e": _q(T / float(c["tau_e_s"]), Q30, "T/tau_e", 1, Q30),
        "g_mv_per_n": _q(float(c["tdc_gain_V_per_N"]) * 1000.0, Q16, "tdc_gain", 1, 1 << 24),
        "ct_n_per_vcount": _q(float(c["piston_comp_N_per_mps"]) * VREL_SCALE, Q16,
                              "piston_comp", 0, 1 << 20),
        "gamma_max_n_per_v": _q(c["gamma_max_N_per_V"], Q16, "gamma_max", 1),
        "phi_hat": _q(c["phi_hat"], Q30, "phi_hat", 0, Q30),
        "piston_lead": _q(c["piston_lead"], Q30, "piston_lead", 0, Q30),
        "osc_du_thr_mv": _q(float(c["osc_du_thr_V"]) * 1000.0, Q16, "osc_du_thr_V", 1, 10000 * Q16),
        "osc_trip": _q(c["osc_trip"], Q30, "osc_trip", 1, Q30 - 1),
        "osc_swing_mv": _q(float(c["osc_swing"]) * float(c["v_max_V"]) * 1000.0, Q16, "osc_swing",
                           Q16, int(round(float(c["v_max_V"]) * 1000.0)) * Q16),
        "osc_window": _q(c["osc_window"], 1, "osc_window", 1, 64),
        "osc_shift": _q(c["osc_shift"], 1, "osc_shift", 1, 10),
        "osc_max_level": _q(c["osc_max_level"], 1, "osc_max_level", 0, 8),
        "sched_enabled": bool(c["sched_enabled"]),
        "sched_leak_vc_per_n": _q(float(c["sched_leak_mps_per_N"]) / VREL_SCALE, Q16, "sched_leak", 0, 1 << 24),
        "sched_slow_vc": _q(float(c["sched_slow_mps"]) / VREL_SCALE, 1, "sched_slow", 1),
        "sched_fast_vc": _q(float(c["sched_fast_mps"]) / VREL_SCALE, 1, "sched_fast", 1),
        "sched_shift": _q(c["sched_shift"], 1, "sched_shift", 1, 12),
        "sched_off_share": _q(c["sched_off_share"], Q30, "sched_off_share", 1, Q30 - 1),
        "sched_on_share": _q(c["sched_on_share"], Q30, "sched_on_share", 0, Q30 - 2),
        "sched_dwell": _q(c["sched_dwell_periods"], 1, "sched_dwell", 0, 65535),
        "sched_step_tc": _q(float(c["sched_step_m"]) / X_SCALE[2], 1, "sched_step", 1),
        "sched_wheel_innov": _q(c["sched_wheel_innov_q16"], 1, "sched_wheel_innov", 0, 1 << 30),
        "sched_settle": _q(c["sched_settle_periods"], 1, "sched_settle", 0, 65535),
        "sched_zero_shift": _q(c["sched_zero_shift"], 1, "sched_zero_shift", 0, 12),
        "sched_cue_rough": _q(c["sched_cue_rough_q16"], 1, "sched_cue_rough", 0, 1 << 30),
        "sched_cue_shift": _q(c["sched_cue_rough_shift"], 1, "sched_cue_rough_shift", 1, 10),
        "sched_step_age": _q(step_age, 1, "sched_step_age", 0, 65535),
        "sched_contact_innov": _q(c["sched_contact_innov_q16"], 1, "sched_contact_innov", 0, 1 << 30),
        "sched_contact_age": _q(int(c["sched_dwell_periods"])
                                - int(c.get("sched_contact_dwell_periods", c["sched_dwell_periods"])), 1,
                                "sched_contact_age", 0, 65535),
        "sched_step_zero_age": _q(step_age + int(c["sched_step_zero_periods"]), 1, "sched_step_zero_age",
                                  0, 65535),
        "bypass_close_periods": _q(c["bypass_close_periods"], 1, "bypass_close_periods", 0, 255),
        "ol_gain_mv_per_n": _q(float(c["open_loop_gain_V_per_N"]) * 1000.0, Q16, "ol_gain", 0, 1 << 24),
        "ol_piston_mv_per_vcount": _q(float(c["open_loop_piston_V_per_mps"]) * 1000.0 * VREL_SCALE,
                                      Q16, "ol_piston", 0, 1 << 24),
        "qual_us": _q(c["qual_s"], 1e6, "qual_s", 1000, 10_000_000),
        "ramp_mv_per_step": max(1, _q(float(c["ramp_V_per_s"]) * T, 1000, "ramp", 1, 10000)),
    }
    return out


def _stability(fx: Mapping[str, Any]) -> float:
    """kappa_max (2 phi_hat + T/tau_e) / 2 from the fixed-point values (< 1 required; the firmware
    compares the same integers exactly)."""
    kappa = fx["gamma_max_n_per_v"] * fx["g_mv_per_n"] / (Q16 * Q16 * 1000.0)
    return kappa * (2.0 * fx["phi_hat"] / Q30 + fx["t_over_tau_e"] / Q30) / 2.0


def stable_exact(fx: Mapping[str, Any]) -> bool:
    """The firmware's integer condition gamma_max*g*(2*phi_hat + T/tau_e) < 2000 * 2^62 (ecu.c)."""
    p = fx["gamma_max_n_per_v"] * fx["g_mv_per_n"]
    return p * (2 * fx["phi_hat"] + fx["t_over_tau_e"]) < 2000 * (1 << 62)


def render(config: Mapping[str, Any]) -> str:
    config = {**DEFAULTS, **config}
    fx = to_fixed(config)
    frac = fx["k_frac"]
    kmax = max(abs(k) for k in fx["k_n_per_count"])
    acc_max = 4 * kmax * 32768
    name = config.get("params", "?")
    arr = lambda v: "{ " + ", ".join(str(int(x)) for x in v) + " }"
    fields = [
        ("k_n_per_count", arr(fx["k_n_per_count"]), f"K [SI] = {[round(float(k), 4) for k in config['K']]}"),
        ("k_frac", f"{frac}U", f"Q{31 - frac}.{frac} N per count"),
        ("force_limit_n", str(fx["force_limit_n"]), f"{float(config['force_limit_N']):.4f} N"),
        ("v_max_mv", str(fx["v_max_mv"]), f"{float(config['v_max_V'])} V"),
        ("mode", f"(uint8_t){fx['mode']}", ""),
        ("t_over_tau_m", str(fx["t_over_tau_m"]), f"tau_m = {config['tau_m_s']} s"),
        ("t_over_tau_e", str(fx["t_over_tau_e"]), f"tau_e = {config['tau_e_s']} s"),
        ("g_mv_per_n", str(fx["g_mv_per_n"]), f"g = {float(config['tdc_gain_V_per_N']):.6g} V/N"),
        ("ct_n_per_vcount", str(fx["ct_n_per_vcount"]), f"cT_hat = {float(config['piston_comp_N_per_mps']):.6g} N/(m/s)"),
        ("gamma_max_n_per_v", str(fx["gamma_max_n_per_v"]), f"{float(config['gamma_max_N_per_V']):.6g} N/V"),
        ("phi_hat", str(fx["phi_hat"]), f"phi_hat = {float(config['phi_hat']):.6g}"),
        ("piston_lead", str(fx["piston_lead"]), f"piston lead = {float(config['piston_lead']):.6g} periods"),
        ("osc_du_thr_mv", str(fx["osc_du_thr_mv"]), f"oscillation monitor: |du| > {float(config['osc_du_thr_V']):.6g} V"),
        ("osc_trip", str(fx["osc_trip"]), f"trip share {float(config['osc_trip']):.6g}"),
        ("osc_swing_mv", str(fx["osc_swing_mv"]), f"swing level = {float(config['osc_swing']):.3g} x v_max"),
        ("osc_window", f"{fx['osc_window']}U", "swing window, periods"),
        ("osc_shift", f"{fx['osc_shift']}U", f"share filter alpha = 2^-{fx['osc_shift']}"),
        ("osc_max_level", f"{fx['osc_max_level']}U", "at most this many halvings (0 = off)"),
        ("sched_enabled", "true" if fx["sched_enabled"] else "false", "mode scheduler (active/passive)"),
        ("sched_leak_vc_per_n", str(fx["sched_leak_vc_per_n"]), f"L/(Ap^2 kas) = {float(config['sched_leak_mps_per_N']):.6g} m/s per N"),
        ("sched_slow_vc", str(fx["sched_slow_vc"]), f"demand event above {float(config['sched_slow_mps']):.6g} m/s"),
        ("sched_fast_vc", str(fx["sched_fast_vc"]), f"passive at once above {float(config['sched_fast_mps']):.6g} m/s"),
        ("sched_shift", f"{fx['sched_shift']}U", f"share filter alpha = 2^-{fx['sched_shift']}"),
        ("sched_off_share", str(fx["sched_off_share"]), f"passive above share {float(config['sched_off_share']):.6g}"),
        ("sched_on_share", str(fx["sched_on_share"]), f"active below share {float(config['sched_on_share']):.6g}"),
        ("sched_dwell", f"{fx['sched_dwell']}U", "minimum periods in a mode"),
        ("sched_step_tc", str(fx["sched_step_tc"]), f"road step: passive at once when |dx3| > {float(config['sched_step_m']):.6g} m per period"),
        ("sched_wheel_innov", str(fx["sched_wheel_innov"]), "road step also when the wheel innovation < -this (Q16.16 counts; 0 = off)"),
        ("sched_settle", f"{fx['sched_settle']}U", "periods passive at 0 V after each (re)start"),
        ("sched_zero_shift", f"{fx['sched_zero_shift']}U", "force zero over the settling steps, alpha = 2^-shift (0 = off)"),
        ("sched_cue_rough", str(fx["sched_cue_rough"]), "wheel cue only while the filtered |innovation| < this (Q16.16 counts; 0 = no gate)"),
        ("sched_cue_shift", f"{fx['sched_cue_shift']}U", f"roughness filter alpha = 2^-{fx['sched_cue_shift']}"),
        ("sched_step_age", f"{fx['sched_step_age']}U", "a road step restarts the dwell at this age (0 = the whole dwell)"),
        ("sched_contact_innov", str(fx["sched_contact_innov"]), "re-contact after a road step's trip: wheel innovation > this (Q16.16 counts; 0 = off)"),
        ("sched_contact_age", f"{fx['sched_contact_age']}U", "... then the dwell's age is at least this"),
        ("sched_step_zero_age", f"{fx['sched_step_zero_age']}U", "a road step's trip: valve at 0 V (not the follow) until the dwell's age is this"),
        ("bypass_close_periods", f"{fx['bypass_close_periods']}U", "activation: valve follows the piston flow while the bypass shuts"),
        ("ol_gain_mv_per_n", str(fx["ol_gain_mv_per_n"]), f"a/b = {float(config['open_loop_gain_V_per_N']):.6g} V/N"),
        ("ol_piston_mv_per_vcount", str(fx["ol_piston_mv_per_vcount"]), f"c/b = {float(config['open_loop_piston_V_per_mps']):.6g} V/(m/s)"),
        ("qual_us", f"{fx['qual_us']}U", "valid-data qualification"),
        ("ramp_mv_per_step", str(fx["ramp_mv_per_step"]), "fail-safe ramp"),
    ]
    by_name = {k: (v, c) for k, v, c in fields}
    if sorted(by_name) != sorted(f for names in GROUPS.values() for f in names):
        raise HeaderError("render's fields and GROUPS (ecu_config_t's layout) disagree")
    lines = []
    for group, names in GROUPS.items():
        lines.append(f"    .{group} = {{")
        for k in names:
            v, c = by_name[k]
            lines.append(f"        .{k} = {v}, {'/* ' + c + ' */' if c else ''}".rstrip())
        lines.append("    },")
    # the state estimator of the same parameter set (plant_sim.control.estimator, est.h)
    lines.append(f"    .est = {{ /* estimator of '{name}' (plant_sim.control.est_header) */")
    params = load_params(name)
    lines.extend(f"        .{k} = {v}," for k, v in c_fields(est_to_fixed(estimator_design(params), params)))
    lines.append("    },")
    # the sensor monitor's thresholds of the same set (plant_sim.control.sens_monitor, sens.h)
    lines.append(f"    .sens = {{ /* sensor monitor of '{name}' (plant_sim.control.sens_monitor) */")
    lines.extend(f"        .{k} = {v}," for k, v in c_fields(sens_to_fixed(params)))
    lines.append("    },")
    body = "\n".join(lines)
    return f"""/*
 * ctl_config.h - GENERATED by plant_sim/control/header.py from plant_sim.control.design.controller_config
 * (parameter set '{name}', mode '{config['mode']}'). Do not edit; `make` regenerates it.
 *
 * Fixed-point formats (firmware/core/ecu.h): LQR gains Q{31 - frac}.{frac} N per CAN count;
 * forces Q16.16 N; voltages Q16.16 mV; T/tau, phi_hat and piston_lead Q2.30; vrel in counts of 1e-4 m/s.
 * Worst-case accumulators with these values:
 *   LQR   |sum k_i x_i| <= 4 * {kmax} * 2^15 = {acc_max} (< 2^{math.log2(acc_max):.1f}; int64 holds 2^63)
 *   TDC   |phi_hat * dF| <= 2^30 * 2^32 = 2^62 before the shift; |g * bracket| <= {fx['g_mv_per_n']} * 2^38 (bracket clamp) < 2^{math.log2(fx['g_mv_per_n'] * 2.0**38):.1f}
 *   open  |ol_gain * r| <= {fx['ol_gain_mv_per_n']} * {fx['force_limit_n']} < 2^{math.log2(max(1, fx['ol_gain_mv_per_n']) * fx['force_limit_n']):.1f}
 * Discrete stability (docs/control-law.md): gamma_max*g*(2*phi_hat+T/tau_e)/2 = {_stability(fx):.4f} (< 1).
 */
#ifndef CTL_CONFIG_H
#define CTL_CONFIG_H

#include "ecu.h"

#define CTL_PARAMS_NAME "{name}"

#define CTL_CONFIG_INIT {{ \\
{body.replace(chr(10), ' ' + chr(92) + chr(10))} \\
}}

#endif /* CTL_CONFIG_H */
"""


def write_header(config: Mapping[str, Any], path: str | Path) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(render(config))
