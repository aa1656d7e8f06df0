"""Ride-first scorecard: what every printed result leads with.

For each run of one road (make sim, the HIL rig's analysis, the evaluation report):
  1. ride against the passive car on the same road and sensor seed - RMS sprung acceleration,
     ISO 2631-1 Wk-weighted acceleration a_w (plant_sim.sim.wk), RMS tyre deflection, RMS
     suspension travel - each as value and as change vs passive;
  2. one met / NOT met verdict on the whole outcome of the run, from the targets of
     plant_sim/sim/ride_targets.toml by the run's role (controller through the actuator, ideal
     actuator, fail-safe state; the passive car is the reference and has none);
  3. force tracking as three numbers (plant_sim.sim.metrics.force_tracking): the error over the
     periods where the reference was reachable, the share of periods where it was not, and the
     unclipped error. The clipped error (band following the loop's own force) is not shown.

The outcome line is the verdict of the shipped controller (and of the fail-safe run when there
is one): no ideal-actuator figure can stand in for it.

A controller run that is NOT met can instead be "passive", counted apart from met and NOT met
(ride_targets.toml [passive], docs/control-law.md "Passive roads"): on a road of the set's
measured passive list (no always-active scaled-gain LQR beat the passive car on any tuning seed)
where the sizing check predicts the actuator cannot deliver, the ECU rode the passive path (active
share <= the limit) and stayed within the open bypass's bound (plant_sim.control.sizing.
bypass_residual: the linear passive car with the bypass's damping beside bs), tyre as "met".
Only cards given the road spec and the run's strut_passive_share can say "passive".

    card = scorecard("low_leak", {"passive": m0, "lqr_ideal": m1, "tdc": m2})
    print(format_card(card))
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, TypeGuard

from plant_sim.control import sizing
from plant_sim.datafile import load_toml
from plant_sim.paths import RIDE_TARGETS
from plant_sim.physics.params import load_params

# (metrics key, label, display scale, unit)
RIDE_METRICS: tuple[tuple[str, str, float, str], ...] = (
    ("rms_sprung_accel", "accel", 1.0, "m/s2"),
    ("rms_wk_accel", "a_w (Wk)", 1.0, "m/s2"),
    ("rms_tire_deflection", "tyre", 1e3, "mm"),
    ("rms_susp_travel", "travel", 1e3, "mm"),
)
TRACKING_METRICS: tuple[tuple[str, str], ...] = (
    ("rms_force_error_reachable", "F err where reachable, N"),
    ("reference_unreachable_share", "unreachable, % of periods"),
    ("rms_force_error_unclipped", "F err unclipped, N"),
)
ROLES = ("reference", "ideal", "failsafe", "controller")


class ScorecardError(ValueError):
    """The targets file is unusable (named key) or a run lacks a ride metric."""


@dataclass(frozen=True)
class Targets:
    reference: str
    ideal: tuple[str, ...]
    failsafe: tuple[str, ...]
    shipped: str
    controller_accel_max: float
    controller_tyre_max: float
    authority_sets: tuple[str, ...]
    authority_retained_min: float
    ideal_accel_max: float
    ideal_tyre_max: float
    failsafe_accel_band: float
    failsafe_tyre_band: float
    passive_active_share_max: float
    passive_roads: dict[str, tuple[str, ...]]    # set -> "CLASS:SPEED" roads no active law beat

    def role(self, run: str) -> str:
        if run == self.reference:
            return "reference"
        if run in self.ideal:
            return "ideal"
        if run in self.failsafe:
            return "failsafe"
        return "controller"


def load_targets(path: Path = RIDE_TARGETS) -> Targets:
    def build(d: dict[str, Any]) -> Targets:
        ro, c, a, i, f, pa = (d["roles"], d["controller"], d["authority"], d["ideal"], d["failsafe"],
                              d["passive"])
        return Targets(
            reference=str(ro["reference"]), ideal=tuple(str(x) for x in ro["ideal"]),
            failsafe=tuple(str(x) for x in ro["failsafe"]), shipped=str(ro["shipped"]),
            controller_accel_max=float(c["accel_change_max"]), controller_tyre_max=float(c["tyre_change_max"]),
            authority_sets=tuple(str(x) for x in a["sets"]),
            authority_retained_min=float(a["accel_reduction_retained_min"]),
            ideal_accel_max=float(i["accel_change_max"]), ideal_tyre_max=float(i["tyre_change_max"]),
            failsafe_accel_band=float(f["accel_band"]), failsafe_tyre_band=float(f["tyre_band"]),
            passive_active_share_max=float(pa["active_share_max"]),
            passive_roads={str(k): tuple(str(r).upper() for r in v) for k, v in pa["roads"].items()})
    return load_toml(path, build, ScorecardError)


_DEFAULT: Targets | None = None


def default_targets() -> Targets:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_targets()
    return _DEFAULT


def _num(v: Any) -> float | None:
    if v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x


def _finite(v: float | None) -> TypeGuard[float]:
    return v is not None and math.isfinite(v)


def _change(v: float | None, ref: float | None) -> float | None:
    if v is None or ref is None or not math.isfinite(ref) or ref <= 0.0:
        return None
    return v / ref - 1.0 if math.isfinite(v) else math.inf


def ride(m: Mapping[str, Any], passive: Mapping[str, Any] | None) -> dict[str, dict[str, float | None]]:
    """{key: {value, change}} for RIDE_METRICS (change None without a passive run)."""
    out = {}
    for key, _, _, _ in RIDE_METRICS:
        v = _num(m.get(key))
        out[key] = dict(value=v, change=_change(v, _num(passive.get(key)) if passive else None))
    return out


def tracking(m: Mapping[str, Any]) -> dict[str, float | None]:
    return {key: _num(m.get(key)) for key, _ in TRACKING_METRICS}


def _check(name: str, value: float | None, limit: float, kind: str) -> dict[str, Any]:
    """kind: 'le' value <= limit, 'ge' value >= limit, 'gt' value > limit, 'abs' |value| <= limit.
    A value that cannot be computed (no passive run, diverged drive) fails."""
    ok = _finite(value) and (value <= limit if kind == "le" else value >= limit if kind == "ge"
                             else value > limit if kind == "gt" else abs(value) <= limit)
    return dict(name=name, value=value, limit=limit, kind=kind, ok=bool(ok))


def retained(run_ride: Mapping[str, Any], ideal_ride: Mapping[str, Any] | None) -> float | None:
    """Share of the ideal LQR's RMS sprung-acceleration reduction the run keeps."""
    if not ideal_ride:
        return None
    red = ideal_ride["rms_sprung_accel"]["change"]
    ch = run_ride["rms_sprung_accel"]["change"]
    if red is None or ch is None or not red < 0.0:
        return None
    return ch / red


@functools.lru_cache(maxsize=None)
def _road_physics(pset: str, road_class: str, speed: float) -> tuple[float, float, float]:
    """(predicted saturation share, the sizing target's largest share, the passive path's accel
    bound) of the sizing check for this set and ISO 8608 road; the share is the larger of the
    valve's and the force limit's (the check's "can deliver" is both <= the target)."""
    r = sizing.check(load_params(pset), f"iso8608:{road_class}:{speed:g}")
    share = max(r["predicted_saturation_share"], r["predicted_force_limit_share"])
    return share, r["max_saturation_share"], r["passive_path"]["accel_change"]


def passive_checks(pset: str, road: str | None, accel_change: float | None, tyre_change: float | None,
                   active_share: float | None, t: Targets) -> list[dict[str, Any]] | None:
    """The checks of the "passive" verdict for a controller run on `road`, or None where none can
    apply (no road given, not an ISO 8608 road of the set's [passive] roads list)."""
    f = (road or "").split(":")
    name = pset.split("#")[0]
    if len(f) < 3 or f[0] != "iso8608" or f"{f[1].upper()}:{f[2]}" not in t.passive_roads.get(name, ()):
        return None
    share, share_max, bound = _road_physics(name, f[1].upper(), float(f[2]))
    return [_check("sizing: predicted saturation (valve or force limit)", share, share_max, "gt"),
            _check("active share", active_share, t.passive_active_share_max, "le"),
            _check("accel vs passive (open-bypass bound)", accel_change, bound, "le"),
            _check("tyre vs passive", tyre_change, t.controller_tyre_max, "le")]


def verdict(pset: str, run: str, run_ride: Mapping[str, Any], ideal_ride: Mapping[str, Any] | None,
            t: Targets, road: str | None = None, active_share: float | None = None) -> dict[str, Any] | None:
    """{role, met, passive, checks[, passive_checks]} for one run; None for the reference run.
    passive: a controller run not met that meets passive_checks (road and active share given)."""
    role = t.role(run)
    if role == "reference":
        return None
    a = run_ride["rms_sprung_accel"]["change"]
    y = run_ride["rms_tire_deflection"]["change"]
    if role == "ideal":
        checks = [_check("accel vs passive", a, t.ideal_accel_max, "le"),
                  _check("tyre vs passive", y, t.ideal_tyre_max, "le")]
    elif role == "failsafe":
        checks = [_check("accel vs passive", a, t.failsafe_accel_band, "abs"),
                  _check("tyre vs passive", y, t.failsafe_tyre_band, "abs")]
    else:
        checks = [_check("accel vs passive", a, t.controller_accel_max, "le"),
                  _check("tyre vs passive", y, t.controller_tyre_max, "le")]
        if pset.split("#")[0] in t.authority_sets:
            checks.append(_check("share of the ideal LQR's accel reduction", retained(run_ride, ideal_ride),
                                 t.authority_retained_min, "ge"))
        met = all(c["ok"] for c in checks)
        pc = None if met else passive_checks(pset, road, a, y, active_share, t)
        if pc is not None:
            return dict(role=role, met=False, passive=all(c["ok"] for c in pc), checks=checks,
                        passive_checks=pc)
    return dict(role=role, met=all(c["ok"] for c in checks), passive=False, checks=checks)


def scorecard(pset: str, mets: Mapping[str, Mapping[str, Any]], targets: Targets | None = None,
              road: str | None = None) -> dict[str, Any]:
    """The card of one road: per run ride (value, change), verdict, tracking; and the outcome.
    road: the road spec, for the "passive" verdict (with each run's strut_passive_share)."""
    t = targets or default_targets()
    pas = mets.get(t.reference)
    rides = {run: ride(m, pas) for run, m in mets.items()}
    ideal_run = next((r for r in t.ideal if r in mets), None)
    ideal_ride = rides.get(ideal_run) if ideal_run else None
    runs: dict[str, dict[str, Any]] = {}
    for run, m in mets.items():
        ps = _num(m.get("strut_passive_share"))
        v = verdict(pset, run, rides[run], ideal_ride, t, road,
                    None if ps is None else 1.0 - ps) if pas else None
        runs[run] = dict(role=t.role(run), ride=rides[run], verdict=v,
                         accel_reduction_retained=retained(rides[run], ideal_ride),
                         tracking=tracking(m) if t.role(run) not in ("reference", "ideal") else None)
    judged = [r for r in (t.shipped, *t.failsafe) if r in runs and runs[r]["verdict"] is not None]
    met = bool(judged) and all(runs[r]["verdict"]["met"] for r in judged)
    passive = bool(judged) and not met and all(runs[r]["verdict"]["met"] or runs[r]["verdict"]["passive"]
                                               for r in judged)
    outcome = dict(runs=judged, met=met, passive=passive,
                   shipped_present=t.shipped in runs,
                   failsafe_present=any(r in runs for r in t.failsafe))
    return dict(params=pset, reference=t.reference, runs=runs, outcome=outcome)


# ------------------------------------------------------------------------------------ text
def _pc(v: float | None, spec: str = "+.1f") -> str:
    if v is None:
        return "-"
    if not math.isfinite(v):
        return "inf"
    return format(100.0 * v, spec) + " %"


def _limit_text(c: Mapping[str, Any]) -> str:
    lim = 100.0 * c["limit"]
    fine = 0.0 < abs(lim) < 1.0       # a bound of tenths of a percent (the open bypass's)
    return {"le": f"<= {lim:+.2f} %" if fine else f"<= {lim:+.0f} %", "ge": f">= {lim:.0f} %",
            "gt": f"> {lim:.0f} %", "abs": f"within +-{lim:.0f} %"}[c["kind"]]


def check_text(c: Mapping[str, Any]) -> str:
    val = _pc(c["value"], ".0f" if c["kind"] in ("ge", "gt") else "+.2f" if 0.0 < abs(c["limit"]) < 0.01 else "+.1f")
    return f"{c['name']} {val} ({_limit_text(c)}) {'ok' if c['ok'] else 'NOT met'}"


def verdict_word(v: Mapping[str, Any] | None) -> str:
    """met / passive / NOT met ("-" for none)."""
    return "-" if v is None else "met" if v["met"] else "passive" if v.get("passive") else "NOT met"


def verdict_text(v: Mapping[str, Any] | None) -> str:
    if v is None:
        return "-"
    text = verdict_word(v) + ": " + "; ".join(check_text(c) for c in v["checks"])
    if v.get("passive_checks"):
        text += " | passive road: " + "; ".join(check_text(c) for c in v["passive_checks"])
    return text


def outcome_line(card: Mapping[str, Any], where: str = "") -> str:
    o = card["outcome"]
    runs = card["runs"]
    head = f"RIDE OUTCOME{(' ' + where) if where else ''} [{card['params']}]: "
    if not o["runs"]:
        return head + ("NOT judged: no shipped-controller run against a passive car"
                       if not o["shipped_present"] else "NOT judged: no passive run")
    parts = [f"{r} {verdict_text(runs[r]['verdict'])}" for r in o["runs"]]
    tail = "" if o["failsafe_present"] else " (no failsafe run here)"
    return head + verdict_word(o) + " <- " + " | ".join(parts) + tail


def format_card(card: Mapping[str, Any], where: str = "") -> str:
    """Outcome line, ride table (value and change vs passive, verdict), tracking table."""
    runs = card["runs"]
    w = max([18] + [len(r) + 2 for r in runs])
    hdr = f"{'run':<{w}s}" + "".join(f"{lab + ' ' + unit:>16s}{'vs pas':>9s}" for _, lab, _, unit in RIDE_METRICS)
    lines = [outcome_line(card, where), "ride vs passive (first):", hdr, "-" * len(hdr)]
    for run, c in runs.items():
        row = f"{run:<{w}s}"
        for key, _, scale, _ in RIDE_METRICS:
            r = c["ride"][key]
            row += (f"{scale * r['value']:16.3f}" if _finite(r["value"]) else f"{'-':>16s}")
            row += f"{_pc(r['change']):>9s}" if run != card["reference"] else f"{'':>9s}"
        v = c["verdict"]
        row += "   " + ("reference" if v is None and c["role"] == "reference" else verdict_word(v))
        lines.append(row)
    lines += [f"  {run} [{c['role']}]: {verdict_text(c['verdict'])}" for run, c in runs.items() if c["verdict"]]
    tr = [(run, c["tracking"]) for run, c in runs.items() if c["tracking"] is not None]
    if tr:
        th = f"{'force tracking':<{w}s}" + "".join(f"{lab:>28s}" for _, lab in TRACKING_METRICS)
        lines += [th]
        for run, t in tr:
            e, s, u = (t[k] for k, _ in TRACKING_METRICS)
            lines.append(f"{run:<{w}s}" + (f"{e:28.1f}" if _finite(e) else f"{'-':>28s}")
                         + (f"{100 * s:28.1f}" if _finite(s) else f"{'-':>28s}")
                         + (f"{u:28.1f}" if _finite(u) else f"{'-':>28s}"))
    return "\n".join(lines)


def compact(card: Mapping[str, Any]) -> dict[str, Any]:
    """JSON-friendly form (verdict texts included) for metrics.json / results.json."""
    out = dict(card)
    out["outcome"] = dict(card["outcome"], text=outcome_line(card))
    out["runs"] = {r: dict(c, verdict_text=verdict_text(c["verdict"])) for r, c in card["runs"].items()}
    return out
