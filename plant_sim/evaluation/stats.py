"""Statistics of the uncertainty sweep, from the case results alone (stored or just computed).

Per loop and subset of the box: n, the nominal case's error, p5/p50/p95/p99 of the tracking error
(loops.TRACK_KEY; a case without a finite error counts as +inf), each of p50/p95/p99 with a 95 %
distribution-free confidence interval (order statistics: the ranks a binomial(n, q) count puts
2.5 % / 97.5 % on), and the unstable share with its 95 % Wilson score interval. With cases on
several roads (the certification form) the same per road class and speed.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats as sps

from . import loops
from .jobs import SWEEP_LOOPS

QUANTILES = (5, 50, 95, 99)
CI_QUANTILES = (50, 95, 99)
CONFIDENCE = 0.95
SUBSETS = {
    "all": lambda r: True,
    "no_extra_delay": lambda r: r["case"]["extra_delay"] == 0,
    "inside_declared_range": lambda r: r["inside_declared_range"],
    "inside_declared_range_no_extra_delay": lambda r: r["inside_declared_range"] and r["case"]["extra_delay"] == 0,
    "inside_declared_range_extra_delay": lambda r: r["inside_declared_range"] and r["case"]["extra_delay"] == 1,
    "predicted_stable": lambda r: r["predict"]["predicted_stable"],
}
SECONDARY = ("rms_sprung_accel", "rms_tire_deflection", "saturation_share", "rms_wk_accel",
             loops.TRACK_REL_KEY, "reference_unreachable_share", "rms_force_error_unclipped")


def _finite_or_inf(v: Iterable[float | None]) -> list[float]:
    return [x if x is not None else math.inf for x in v]


def _pct(v: Iterable[float | None], q: float) -> float | None:
    """The q-th percentile, +inf where it falls among the infinite ones (numpy's interpolation
    gives nan there: inf - inf)."""
    x = _finite_or_inf(v)
    if not x:
        return None
    with np.errstate(invalid="ignore"):
        r = float(np.percentile(x, q))
    return math.inf if math.isnan(r) else r


def quantile_ci(v: Iterable[float | None], q: float, confidence: float = CONFIDENCE) -> list[float | None]:
    """[lo, hi] covering the q-th percentile with `confidence` (order statistics); None where the
    sample is too small for the interval to close on that side."""
    x = sorted(_finite_or_inf(v))
    n = len(x)
    if not n:
        return [None, None]
    a = (1.0 - confidence) / 2.0
    lo = int(sps.binom.ppf(a, n, q / 100.0))          # ranks, 1-based: x_(lo) <= quantile <= x_(hi)
    hi = int(sps.binom.ppf(1.0 - a, n, q / 100.0)) + 1
    return [x[lo - 1] if lo >= 1 else None, x[hi - 1] if hi <= n else None]


def share_ci(k: int, n: int, confidence: float = CONFIDENCE) -> list[float | None]:
    """Wilson score interval of a share k/n."""
    if n == 0:
        return [None, None]
    z = float(sps.norm.ppf(0.5 + confidence / 2.0))
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, c - h), min(1.0, c + h)]


def bare_unstable(case_result: Mapping[str, Any]) -> bool:
    """The probe of the bare TDC law (monitor off) in one case: what the prediction is about."""
    t = case_result["loops"]["tdc"]
    return bool((t.get("probe_bare") or {}).get("unstable", t.get("unstable")))


def went_passive(loop_result: Mapping[str, Any]) -> bool:
    """The ECU latched OSC_PERSISTS (valve ramped to 0 V) in the road drive or the probe."""
    return bool(loop_result.get("osc_persists") or (loop_result.get("probe") or {}).get("osc_persists"))


def _finite(v: float | None) -> bool:
    return v is not None and math.isfinite(v)


def loop_stats(rs: Sequence[Mapping[str, Any]], loop: str, nominal: Mapping[str, Any]) -> dict[str, Any]:
    """The figures of one loop over the case results `rs` (module docstring)."""
    e = [r["loops"][loop].get(loops.TRACK_KEY) for r in rs]
    d: dict[str, Any] = dict(n=len(rs), nominal=nominal["loops"][loop].get(loops.TRACK_KEY),
             nominal_rel=nominal["loops"][loop].get(loops.TRACK_REL_KEY))
    for q in QUANTILES:
        d[f"p{q}"] = _pct(e, q)
    for q in CI_QUANTILES:
        d[f"p{q}_ci95"] = quantile_ci(e, q)
    d["p95_over_nominal"] = d["p95"] / d["nominal"] if _finite(d["p95"]) and d["nominal"] else None
    d["unstable"] = int(sum(bool(r["loops"][loop].get("unstable")) for r in rs))
    d["unstable_share"] = d["unstable"] / len(rs) if rs else None
    d["unstable_share_ci95"] = share_ci(d["unstable"], len(rs))
    d["detuned"] = int(sum(bool(r["loops"][loop].get("detuned")) for r in rs))
    d["passive"] = int(sum(went_passive(r["loops"][loop]) for r in rs))
    for key in SECONDARY:
        vals = [r["loops"][loop].get(key) for r in rs]
        d[f"{key}_p50"] = _pct(vals, 50)
        d[f"{key}_p95"] = _pct(vals, 95)
    return d


def road_group(road_spec: str) -> str:
    """'C:20' of 'iso8608:C:20:3:31': the road class and speed of a case."""
    return ":".join(road_spec.split(":")[1:3])


def sweep_stats(nom: Mapping[str, Any], results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    st: dict[str, Any] = {}
    present = sorted({lp for r in results for lp in r["loops"]}, key=SWEEP_LOOPS.index)
    for loop in present:
        for subset, keep in SUBSETS.items():
            st.setdefault(loop, {})[subset] = loop_stats([r for r in results if keep(r)], loop, nom)
    roads = sorted({r["road"] for r in results if "road" in r})
    if len(roads) > 1:
        groups = sorted({road_group(s) for s in roads})
        st["by_road"] = {loop: {g: loop_stats([r for r in results if road_group(r["road"]) == g], loop, nom)
                                for g in groups} for loop in present}
    # prediction vs probe (TDC)
    st["inside_declared_range_unstable_by_delay"] = {
        str(d): int(sum(bool(r["loops"]["tdc"].get("unstable")) for r in results
                        if r["inside_declared_range"] and r["case"]["extra_delay"] == d)) for d in (0, 1)}
    st["inside_declared_range_unstable_written_condition_holds"] = int(sum(
        bare_unstable(r) and r["predict_no_delay"]["predicted_stable"]
        for r in results if r["inside_declared_range"]))
    conf = dict(tp=0, tn=0, fp=0, fn=0)
    for r in results:
        pu = not r["predict"]["predicted_stable"]
        eu = bare_unstable(r)
        conf[("t" if pu == eu else "f") + ("p" if eu else "n")] += 1
    st["tdc_prediction_vs_probe"] = conf
    st["tdc_predicted_unstable_share"] = float(np.mean([not r["predict"]["predicted_stable"]
                                                        for r in results])) if results else None
    return st
