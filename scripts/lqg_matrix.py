#!/usr/bin/env python3
"""Estimated-state controller (LQG, docs/estimator.md) beside the full-state one on untuned roads,
and the accelerometer-bias drift test.

    .venv/bin/python scripts/lqg_matrix.py                        # seeds 11-15, every set
    .venv/bin/python scripts/lqg_matrix.py --sets authority --seeds 11 --workers 1
    .venv/bin/python scripts/lqg_matrix.py --drift-only           # the 60 s bias test alone
    .venv/bin/python scripts/lqg_matrix.py --run lqg_fx           # on the fixed-point estimator

Rows: scripts/ride_matrix.py's roads (ISO 8608 A-D x 10/20/30 m/s x road seeds, bump and pothole
at 10/20 m/s) and its machinery (evaluate: passive, tdc = the shipped full-state controller, lqg =
the same golden law closed on plant_sim.control.estimator from the strut's sensors). Per row:
    share = lqg's accel reduction vs passive / tdc's (rows where tdc improves on passive);
    target met = share >= 90 % and lqg tyre <= passive + 15 % (ride_matrix.SHIP_TYRE_MAX).
Also the RMS estimation error per state (x1..x4; x3 on the road and while the tyre is lifted).
Drift: 60 s drives with both accelerometer biases at +- the rated worst value ([strut_sensors]),
the estimated velocities' error mean over the first and the last 10 s and its slope.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import ride_matrix as rm  # noqa: E402
from plant_sim import console  # noqa: E402
from plant_sim.control import design  # noqa: E402
from plant_sim.control.estimator import estimator_design  # noqa: E402
from plant_sim.physics.params import load_params  # noqa: E402
from plant_sim.physics.roads import from_spec  # noqa: E402
from plant_sim.sim.closed_loop import closed_loop  # noqa: E402

SHARE_MIN = 0.90                      # the target: >= 90 % of the full-state accel reduction
# Below this reduction by the full-state controller (the passive-path rows, within 1 % of the
# car without an actuator) the share is a ratio of two noise-level numbers: counted apart too.
SMALL_REDUCTION = 0.01
EST_KEYS = ("est_x1", "est_x2", "est_x3", "est_x4", "est_x3_road", "est_x3_lifted")
DRIFT_ROAD = "iso8608:A:20:60:11"     # 60 s, untuned seed
DRIFT_WINDOW_S = 10.0
DRIFT_SETS = ("seed", "authority")
ESTIMATED = ("lqg", "lqg_fx")         # closed_loop's estimated-state runs with the force loop


def verdict(row: dict) -> dict:
    pas, tdc, lqg = row["passive"], row["tdc"], row["lqg"]
    red_t = 1.0 - tdc["accel"] / pas["accel"]
    red_l = 1.0 - lqg["accel"] / pas["accel"]
    tyre_t, tyre_l = tdc["tyre"] / pas["tyre"] - 1.0, lqg["tyre"] / pas["tyre"] - 1.0
    v = {"tdc_accel": -red_t, "lqg_accel": -red_l, "tdc_tyre": tyre_t, "lqg_tyre": tyre_l,
         "applies": bool(red_t > 0.0), **{k: lqg[k] for k in EST_KEYS},
         "lifted_share": lqg["lifted_share"]}
    v["share"] = red_l / red_t if red_t > 0.0 else math.nan
    v["met"] = bool(v["share"] >= SHARE_MIN and tyre_l <= rm.SHIP_TYRE_MAX) if v["applies"] else None
    return v


def render(table: dict) -> str:
    hdr = (f"{'set':<10s} {'road':<28s} {'tdc acc':>8s} {'lqg acc':>8s} {'share':>6s} {'tdc tyre':>8s} "
           f"{'lqg tyre':>8s} {'target':>8s} {'e x1 mm':>7s} {'e x2':>6s} {'e x3 mm':>7s} {'road':>5s} "
           f"{'lift':>5s} {'e x4':>6s}")
    lines = [hdr, "-" * len(hdr)]
    for (p, s), row in table.items():
        v = verdict(row)
        mark = "-" if v["met"] is None else ("met" if v["met"] else "NOT met")
        share = f"{100 * v['share']:.0f}%" if v["applies"] else "-"
        lines.append(f"{p:<10s} {s:<28s} {100 * v['tdc_accel']:+7.1f}% {100 * v['lqg_accel']:+7.1f}% "
                     f"{share:>6s} {100 * v['tdc_tyre']:+7.1f}% {100 * v['lqg_tyre']:+7.1f}% {mark:>8s} "
                     f"{1e3 * v['est_x1']:7.3f} {v['est_x2']:6.3f} {1e3 * v['est_x3']:7.3f} "
                     f"{1e3 * v['est_x3_road']:5.2f} {1e3 * v['est_x3_lifted']:5.2f} {v['est_x4']:6.3f}")
    lines.append("")
    lines += summary(table)
    return "\n".join(lines)


def summary(table: dict) -> list[str]:
    out = []
    for p in dict.fromkeys(k[0] for k in table):
        vs = [verdict(r) for (q, _), r in table.items() if q == p]
        app = [v for v in vs if v["applies"]]
        met = sum(bool(v["met"]) for v in app)
        shares = [v["share"] for v in app]
        est = {k: float(np.sqrt(np.nanmean([v[k] ** 2 for v in vs]))) for k in EST_KEYS}
        big = [v for v in app if -v["tdc_accel"] >= SMALL_REDUCTION]
        small = [v for v in app if -v["tdc_accel"] < SMALL_REDUCTION]
        out.append(f"{p:<10s} target met on {met} of {len(app)} rows where tdc improves on passive"
                   f" ({len(vs)} rows); on {sum(bool(v['met']) for v in big)} of {len(big)} where it "
                   f"improves by >= {100 * SMALL_REDUCTION:.0f} %; the other {len(small)}: lqg accel "
                   + (rm._span([v["lqg_accel"] for v in small]) + " %" if small else "-"))
        out.append(f"{'':<10s} share min {100 * min(shares, default=math.nan):.0f} %, "
                   f"median {100 * float(np.median(shares)) if shares else math.nan:.0f} %; "
                   f"lqg tyre max {100 * max(v['lqg_tyre'] for v in vs):+.1f} % (tdc "
                   f"{100 * max(v['tdc_tyre'] for v in vs):+.1f} %)")
        out.append(f"{'':<10s} RMS estimation error over the rows: x1 {1e3 * est['est_x1']:.3f} mm, "
                   f"x2 {est['est_x2']:.4f} m/s, x3 {1e3 * est['est_x3']:.3f} mm (road "
                   f"{1e3 * est['est_x3_road']:.3f}, lifted {1e3 * est['est_x3_lifted']:.3f}), "
                   f"x4 {est['est_x4']:.4f} m/s")
    return out


def markdown(table: dict) -> str:
    """Per set and road class: lqg / tdc accel change (min..max over seeds per speed), share, met."""
    out = ["| set | road | tdc accel | lqg accel | share | lqg tyre (max) | met | est x2 / x3 / x4 |",
           "|---|---|---|---|---|---|---|---|"]
    for (p, cls), by in rm.by_class(table, lambda _p, _s, row: verdict(row)).items():
        cols = list(by.values())
        name = rm.class_name(cls, by)
        acc = lambda key: " / ".join(rm._span([v[key] for v in c]) for c in cols) + " %"
        shares = [[v["share"] for v in c if v["applies"]] for c in cols]
        share = " / ".join(rm._span(x, "{:.0f}") if x else "-" for x in shares) + " %"
        tyre = " / ".join(f"{100 * max(v['lqg_tyre'] for v in c):+.1f}" for c in cols) + " %"
        met = " / ".join(f"{sum(bool(v['met']) for v in c)}/{sum(v['applies'] for v in c)}" for c in cols)
        allv = [v for c in cols for v in c]
        est = (f"{np.sqrt(np.mean([v['est_x2'] ** 2 for v in allv])):.3f} m/s / "
               f"{1e3 * np.sqrt(np.mean([v['est_x3'] ** 2 for v in allv])):.2f} mm / "
               f"{np.sqrt(np.mean([v['est_x4'] ** 2 for v in allv])):.3f} m/s")
        out.append(f"| {p} | {name} | {acc('tdc_accel')} | {acc('lqg_accel')} | {share} | {tyre} | "
                   f"{met} | {est} |")
    return "\n".join(out)


def with_bias_sign(params, sign: float):
    """The parameter set with both accelerometer biases at sign x their rated worst value."""
    s = params.strut_sensors
    return dataclasses.replace(params, strut_sensors=dataclasses.replace(
        s, body_accel_bias=sign * abs(s.body_accel_bias), wheel_accel_bias=sign * abs(s.wheel_accel_bias)))


def drift(pset: str, sign: float, road_spec: str = DRIFT_ROAD, estimator: str | None = None,
          run: str = "lqg") -> dict:
    """Velocity-estimate error of a 60 s lqg (or lqg_fx) drive with the biases at sign x the rated
    worst (estimator: an estimator.toml instead of the committed one)."""
    p = with_bias_sign(load_params(pset), sign)
    road = from_spec(road_spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = closed_loop(p, road, run, design.controller_config(p),
                          estimator=estimator_design(p, path=estimator) if estimator else None)
    t = res["t"][:-1]
    out = {"set": pset, "sign": sign, "road": road_spec, "run": run,
           "bias_body": p.strut_sensors.body_accel_bias, "bias_wheel": p.strut_sensors.wheel_accel_bias}
    first, last = t < DRIFT_WINDOW_S, t >= t[-1] - DRIFT_WINDOW_S
    later = t >= DRIFT_WINDOW_S
    for i, name in ((1, "x2"), (3, "x4")):
        e = res["x_est"][:, i] - res["x"][:-1, i]
        out[f"{name}_mean_first"] = float(np.mean(e[first]))
        out[f"{name}_mean_last"] = float(np.mean(e[last]))
        out[f"{name}_slope_per_s"] = float(np.polyfit(t[later], e[later], 1)[0])
    out["bias_body_est_end"], out["bias_wheel_est_end"] = (float(v) for v in res["x_est"][-1, 4:6])
    return out


def render_drift(rows: list[dict]) -> str:
    lines = [f"bias drift ({rows[0]['road']}, {rows[0]['run']}, both accelerometer biases at +-rated worst; "
             f"velocity-estimate error mean over the first / last {DRIFT_WINDOW_S:.0f} s, slope after "
             f"{DRIFT_WINDOW_S:.0f} s):"]
    for r in rows:
        lines.append(
            f"  {r['set']:<10s} bias {r['bias_body']:+.2f} / {r['bias_wheel']:+.2f} m/s^2: "
            f"x2 {r['x2_mean_first']:+.4f} / {r['x2_mean_last']:+.4f} m/s "
            f"({1e3 * r['x2_slope_per_s']:+.3f} mm/s per s), x4 {r['x4_mean_first']:+.4f} / {r['x4_mean_last']:+.4f} m/s "
            f"({1e3 * r['x4_slope_per_s']:+.3f} mm/s per s); bias estimates at 60 s "
            f"{r['bias_body_est_end']:+.3f} / {r['bias_wheel_est_end']:+.3f}")
    lines.append(f"  (a velocity integrated from the raw body accelerometer would be off by "
                 f"{abs(rows[0]['bias_body']) * 60:.0f} m/s after 60 s)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = console.ArgumentParser(prog="lqg_matrix", description=__doc__.split("\n")[0])
    ap.add_argument("--sets", nargs="+", default=list(rm.SETS))
    ap.add_argument("--seeds", nargs="+", type=int, default=list(rm.REPORT_SEEDS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", nargs="+", default=[], help="road-spec substrings to keep")
    ap.add_argument("--estimator", help="estimator.toml to use instead of the committed one")
    ap.add_argument("--run", choices=ESTIMATED, default="lqg",
                    help="the estimated-state run in the lqg column: lqg (double-precision estimator) "
                         "or lqg_fx (the fixed-point core's, plant_sim.control.est_golden)")
    ap.add_argument("--json", help="also write rows and the drift test as JSON")
    ap.add_argument("--markdown", help="also write the docs' per-class table here")
    ap.add_argument("--drift-only", action="store_true", help="only the 60 s bias-drift drives")
    ap.add_argument("--no-drift", action="store_true", help="skip the bias-drift drives")
    a = ap.parse_args(argv)
    bad = sorted(set(a.sets) - set(rm.SETS))
    if bad:
        print(f"lqg_matrix: error: unknown set(s) {bad}; valid: {', '.join(rm.SETS)}", file=sys.stderr)
        return 2
    rm.ONLY = tuple(a.only)
    out: dict = {}
    if not a.drift_only:
        used = sorted(set(a.seeds) & set(rm.TUNING_SEEDS))
        print(f"lqg matrix: sets {a.sets}, road seeds {a.seeds}"
              + (f" (TUNING seeds {used}: not an evaluation)" if used else " (untuned)"), flush=True)
        table = rm.evaluate(tuple(a.sets), tuple(a.seeds), runs=("tdc", a.run), workers=a.workers,
                            estimator=a.estimator)
        for row in table.values():
            row["lqg"] = row.pop(a.run)
        print(render(table), flush=True)
        out["rows"] = [{"set": p, "road": s, **verdict(row), "runs": row} for (p, s), row in table.items()]
        if a.markdown:
            Path(a.markdown).parent.mkdir(parents=True, exist_ok=True)
            Path(a.markdown).write_text(markdown(table) + "\n")
    if not a.no_drift:
        rows = [drift(p, sign, estimator=a.estimator, run=a.run)
                for p in DRIFT_SETS if p in a.sets for sign in (1.0, -1.0)]
        if rows:
            print(render_drift(rows))
        out["drift"] = rows
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
