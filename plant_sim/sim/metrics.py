"""Shared ride and force-tracking metrics (offline sim, HIL reports, tests).

Force-tracking error (the HIL targets' definition, used by `make sim` and `make hil`):

    e(k) = F(k+1) - r_c(k),    r_c(k) = clip(r(k), F_lo(k), F_hi(k))

  * r(k) is the force reference issued by the controller at the start of period k (after its
    own +/-F_lim saturation, i.e. what goes into CMD_ForceRef), F(k+1) the force at the end of that
    period (the next sample);
  * [F_lo(k), F_hi(k)] is what the actuator can deliver at that instant: the force reached at the
    end of the period with the valve held fully open (-v_max / +v_max) for the whole period,
    starting from the force F(k), with the piston velocity moving linearly from vrel(k) to
    vrel(k+1) (as the suspension actually moved; the valve cannot change that within one period),
    integrated on the nonlinear actuator model (orifice law eq 5, continuity eq 6 with leakage,
    relief limit) by `reachable_force`. A reference outside that band cannot be met by any
    command, so it is not counted as a tracking error; whatever the controller loses inside the
    band is.
  * reported beside it: the same error against the unclipped reference (r(k) vs F(k+1)) and the
    undelayed one (r(k) vs F(k), the force at the instant the reference is issued), and
    rms_force_error_rel = RMS(e) / RMS(r_c).

  The clipped error is NOT a headline or a target: where the loop runs away, the band
  follows the loop's own force and the error stays small. What the scorecard
  (plant_sim.sim.scorecard) reports instead, all from the same band:
  * rms_force_error_reachable: RMS of F(k+1) - r(k) over the periods where r(k) was inside the
    band (r_c(k) = r(k)), i.e. where the actuator could have delivered the reference;
    (rms_force_error_reachable_rel: the same over the RMS of r(k) in those periods);
  * reference_unreachable_share: the share of periods where it was not;
  * rms_force_error_unclipped: RMS of F(k+1) - r(k) over every period.

  How honest the band is (measured on the 10 s class C drive at 20 m/s, TDC at 1 kHz): in the
  periods where the valve was held at +v_max, F(k+1) equals F_hi(k) within 0.6 N RMS (seed) /
  31 N RMS (low_leak; the piston velocity is not linear within the period); against the exact
  counterfactual (the plant restarted from its true state at k and driven one period at -/+v_max,
  so the wheel also moves under that force) the band edges are 18 N (seed) / 660 N (low_leak) RMS
  wider, i.e. the rule counts a little more as reachable than the actuator could deliver (the
  error it reports errs on the pessimistic side); the tracking error with the exact band is
  74.3 N vs 74.4 N (seed), 212.8 N vs 214.5 N (low_leak).

  The pressure is integrated with RK4 in enough sub-steps that a h <= 1 for the fastest pressure
  pole the model has, a = 4 beta/V (L + kv xv_max / (2 sqrt(Ps - p_relief))) (leakage plus the
  orifice's own flow-pressure slope at full opening near the relief setting): a fixed sub-step
  count is unstable for a leaky actuator (RK4 needs a h < 2.78) and the band then blows up.

Saturation share: share of control periods in which the valve command was at +/-v_max, or the plant
reported an end-stop / relief limit, or the force reference was clipped to +/-F_lim.
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from plant_sim.physics.actuator import ActuatorLike
from plant_sim.physics.roads import DEFAULT_DT
from plant_sim.sim import wk


def rms(x: npt.ArrayLike) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def _get(obj: ActuatorLike, key: str) -> float:
    return obj[key] if isinstance(obj, dict) else getattr(obj, key)


def pressure_pole_max(act: ActuatorLike) -> float:
    """1/s, the fastest pressure pole of the nonlinear actuator: 4 beta/V times the leakage plus
    the orifice's flow-pressure slope kv xv_max / (2 sqrt(Ps - |Pl|)) at full opening and |Pl| at
    the relief setting (its largest value)."""
    Ps, P0 = float(_get(act, "Ps")), float(_get(act, "P0"))
    p_rel = _p_relief(act)
    kv = float(_get(act, "kq")) / math.sqrt(Ps - P0)
    xv_max = float(_get(act, "ksv")) * float(_get(act, "ka")) * float(_get(act, "v_max"))
    slope = kv * xv_max / (2.0 * math.sqrt(max(Ps - p_rel, 1e-9 * Ps)))
    return 4.0 * float(_get(act, "beta")) / float(_get(act, "V")) * (float(_get(act, "leakage")) + slope)


def band_substeps(act: ActuatorLike, T: float = 1e-3, min_substeps: int = 8) -> int:
    """RK4 sub-steps per period for reachable_force: a h <= 1 at the fastest pole."""
    return max(int(min_substeps), int(math.ceil(pressure_pole_max(act) * T)))


def _p_relief(act: ActuatorLike) -> float:
    has = hasattr(act, "p_relief") or (isinstance(act, dict) and "p_relief" in act)
    return float(_get(act, "p_relief")) if has else float(_get(act, "Ps"))


def reachable_force(act: ActuatorLike, F: npt.ArrayLike, vrel: npt.ArrayLike, T: float = 1e-3,
                    substeps: int | None = None,
                    vrel_end: npt.ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(F_lo, F_hi) arrays: force after one period T with the valve at -v_max / +v_max, from force
    F and piston velocity vrel (held, or moving linearly to vrel_end), on the nonlinear actuator of
    plant_sim.physics.actuator (q = kv xv sqrt(Ps - sgn(xv) Pl), dPl/dt = 4beta/V (q - L Pl - Ap kas vrel),
    |Pl| <= p_relief). RK4 with `substeps` sub-steps (default band_substeps(act, T): a h <= 1 at
    the fastest pressure pole, never fewer than 8); vectorised over F and vrel."""
    Ap, Ps, P0 = float(_get(act, "Ap")), float(_get(act, "Ps")), float(_get(act, "P0"))
    kv = float(_get(act, "kq")) / math.sqrt(Ps - P0)
    kP = 4.0 * float(_get(act, "beta")) / float(_get(act, "V"))
    leak = float(_get(act, "leakage"))
    pist = Ap * float(_get(act, "kas"))
    p_rel = _p_relief(act)
    if substeps is None:
        substeps = band_substeps(act, T)
    xv_max = float(_get(act, "ksv")) * float(_get(act, "ka")) * float(_get(act, "v_max"))
    F = np.asarray(F, float)
    v0 = np.broadcast_to(np.asarray(vrel, float), F.shape)
    v1 = v0 if vrel_end is None else np.broadcast_to(np.asarray(vrel_end, float), F.shape)
    h = T / substeps
    out = []
    for xv in (-xv_max, xv_max):
        sg = 1.0 if xv >= 0 else -1.0
        P = np.clip(F / Ap, -p_rel, p_rel)

        def f(P: np.ndarray, s: float) -> np.ndarray:
            vr = v0 + (v1 - v0) * s
            return kP * (kv * xv * np.sqrt(np.maximum(Ps - sg * P, 0.0)) - leak * P - pist * vr)

        for i in range(substeps):
            s0 = i / substeps
            k1 = f(P, s0)
            k2 = f(P + 0.5 * h * k1, s0 + 0.5 / substeps)
            k3 = f(P + 0.5 * h * k2, s0 + 0.5 / substeps)
            k4 = f(P + h * k3, s0 + 1.0 / substeps)
            P = np.clip(P + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), -p_rel, p_rel)
        out.append(P * Ap)
    return out[0], out[1]


def clipped_reference(act: ActuatorLike, r: npt.ArrayLike, F: npt.ArrayLike, vrel: npt.ArrayLike,
                      T: float = 1e-3) -> np.ndarray:
    """r(k) clipped to the force the actuator can reach at the end of period k from F(k)
    (reachable_force with vrel moving from vrel(k) to vrel(k+1)): the reference the tracking
    metric compares F(k+1) with. F and vrel need one sample more than r."""
    ra = np.asarray(r, float)
    n = len(ra)
    F0 = np.asarray(F, float)[:n]
    v = np.asarray(vrel, float)
    lo, hi = reachable_force(act, F0, v[:n], T, vrel_end=v[1:n + 1])
    return np.clip(ra, lo, hi)


def force_tracking(act: ActuatorLike, r: npt.ArrayLike, F: npt.ArrayLike, vrel: npt.ArrayLike,
                   T: float = 1e-3, active: npt.ArrayLike | None = None) -> dict[str, float]:
    """Force-tracking metrics from per-period arrays r(k), F(k), vrel(k), k = 0..n (F and vrel
    have the sample after the last reference, or the last reference is dropped). Dict (SI).

    `active` (bool per period, optional): the periods the force loop ran (bypass closed). The
    ride scheduler's passive periods track nothing (bypass open, the valve following the piston's
    flow), so every figure
    is over the active periods only, and their complement is reported as strut_passive_share."""
    ra, Fa, va = np.asarray(r, float), np.asarray(F, float), np.asarray(vrel, float)
    n = min(len(ra), len(Fa) - 1, len(va) - 1)
    on = np.ones(max(n, 0), bool) if active is None else np.asarray(active, bool)[:max(n, 0)]
    if n <= 0 or not on.any():
        return dict(rms_force_error=math.nan, rms_force_error_unclipped=math.nan,
                    rms_force_error_undelayed=math.nan, rms_force_error_rel=math.nan,
                    rms_force_ref_clipped=math.nan, reference_unreachable_share=math.nan,
                    rms_force_error_reachable=math.nan, rms_force_ref_reachable=math.nan,
                    rms_force_error_reachable_rel=math.nan,
                    strut_passive_share=1.0 if n > 0 else math.nan)
    rc = clipped_reference(act, ra[:n], Fa, va, T)[on]
    r_on, F0, F1 = ra[:n][on], Fa[:n][on], Fa[1:n + 1][on]
    e = F1 - rc
    rrc = rms(rc)
    reach = rc == r_on
    return dict(
        strut_passive_share=float(1.0 - np.mean(on)),
        rms_force_error_reachable=rms((F1 - r_on)[reach]) if reach.any() else math.nan,
        rms_force_ref_reachable=rms(r_on[reach]) if reach.any() else math.nan,
        rms_force_error_reachable_rel=(rms((F1 - r_on)[reach]) / rms(r_on[reach])
                                       if reach.any() and rms(r_on[reach]) > 0 else math.nan),
        rms_force_error=rms(e),
        rms_force_error_unclipped=rms(F1 - r_on),
        rms_force_error_undelayed=rms(F0 - r_on),
        rms_force_error_rel=rms(e) / rrc if rrc > 0 else math.nan,
        rms_force_ref_clipped=rrc,
        reference_unreachable_share=float(np.mean(rc != r_on)),
    )


def ride(sprung_accel: npt.ArrayLike, susp_travel: npt.ArrayLike, tire_deflection: npt.ArrayLike,
         dt: float = DEFAULT_DT) -> dict[str, float]:
    """RMS sprung acceleration, suspension travel, tyre deflection, and the ISO 2631-1 Wk-weighted
    acceleration a_w (plant_sim.sim.wk; NaN when the acceleration is not finite)."""
    a = np.asarray(sprung_accel, float)
    aw = wk.weighted_rms(a, 1.0 / dt) if a.size and np.all(np.isfinite(a)) else math.nan
    return dict(rms_sprung_accel=rms(a), rms_wk_accel=aw, rms_susp_travel=rms(susp_travel),
                rms_tire_deflection=rms(tire_deflection))
