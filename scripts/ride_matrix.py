#!/usr/bin/env python3
"""Ride matrix: the shipped controller (LQR + TDC + mode scheduler on the ECU's estimate) and the
safe state against the passive car, on roads no tuning used.

    .venv/bin/python scripts/ride_matrix.py                   # report seeds 11-15, every set
    .venv/bin/python scripts/ride_matrix.py --seeds 1 2 3     # the tuning seeds
    .venv/bin/python scripts/ride_matrix.py --sets seed --json build/ride/seed.json
    .venv/bin/python scripts/ride_matrix.py --before OLD.toml   # + before/after of the rows not met
    .venv/bin/python scripts/ride_matrix.py --fresh-events      # + event roads no choice used

Roads: ISO 8608 classes A-D at 10/20/30 m/s, 10 s, for each road seed, plus the evaluation's bump
(5 cm, 2 m) and pothole (4 cm, 0.5 m) at 10 and 20 m/s. Runs per road: `passive` (the car without an
actuator), the shipped controller (--ship: `lqg_fx`, the ECU's path since issue 17: the strut's
readings in counts, the bit-exact fixed-point estimate, the golden law; `tdc`: the same law on the
full state, what shipped before), `failsafe` (valve at 0 V, bypass commanded open from t = 0), and
`lqr_ideal` (ideal force; its reduction is the authority target's reference). On the event roads
the shipped run is driven with EVENT_NOISE_DRAWS sensor-noise draws (--event-draws) and scored on
their mean; the table prints the draws' own spread beside the row.

Targets per row (docs/control-law.md, "Mode scheduler"):
  ship   shipped accel <= passive and shipped tyre <= passive + 15 %; a row not met is "passive"
         instead, counted apart, where the installed actuator cannot beat the passive car and the
         ECU rode like it (plant_sim/sim/ride_targets.toml [passive], scorecard.passive_checks:
         a road of the set's measured list, the sizing check's "can NOT deliver", active share
         <= 5 %, accel within the open bypass's bound, tyre <= +15 %);
  auth   authority only: shipped keeps >= 90 % of lqr_ideal's acceleration reduction (tyre as ship);
  safe   failsafe accel and tyre within +-10 % of passive (classes B-D and the events).
Tuning seeds of controller.toml [scheduler]: 1, 2, 3. Golden model, 2 processes: ~2 min.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from plant_sim.sim import scorecard  # noqa: E402

SETS = ("seed", "low_leak", "authority")
CLASSES = ("A", "B", "C", "D")
SPEEDS = (10, 20, 30)
REPORT_SEEDS = (11, 12, 13, 14, 15)
TUNING_SEEDS = (1, 2, 3)
EVENTS = ("bump:0.05:2:{v}:3:0.5", "pothole:0.04:0.5:{v}:3:0.5")
EVENT_SPEEDS = (10, 20)
# --fresh-events: potholes of other depths, lengths and speeds that no choice was made on (the
# events above are the same roads in tuning and report)
FRESH_EVENTS = ("pothole:0.03:1.0:15:3:0.5", "pothole:0.06:0.8:25:3:0.5", "pothole:0.02:0.3:30:3:0.5",
                "pothole:0.05:0.6:12:3:0.5")
# An event row (3 s) rides near passive and its verdict moves with the sensors' noise draw: the
# shipped run is driven with this many sensor seeds (closed_loop's default first, then the next
# ones) and scored on the mean RMS over them; the 10 s ISO rows average the noise themselves.
EVENT_NOISE_DRAWS = 5
SHIP_TYRE_MAX = 0.15          # tyre deflection <= passive + 15 %
AUTH_SHARE_MIN = 0.90         # authority keeps >= 90 % of the ideal LQR's accel reduction
SAFE_BAND = 0.10              # safe state within +-10 % of passive
SAFE_CLASSES = ("B", "C", "D")


ONLY: tuple[str, ...] = ()   # --only: keep the roads whose spec contains one of these
BEFORE_RUN = "ship_before"   # --before: the shipped controller with another controller.toml
SHIPS = ("lqg_fx", "tdc")     # --ship: the ECU's path (default), the full-state law
SHIP = SHIPS[0]


def roads(seeds, fresh_events: bool = False) -> list[str]:
    out = [f"iso8608:{c}:{v}:10:{s}" for c in CLASSES for v in SPEEDS for s in seeds]
    out += [e.format(v=v) for e in EVENTS for v in EVENT_SPEEDS]
    out += list(FRESH_EVENTS) if fresh_events else []
    return [r for r in out if not ONLY or any(o in r for o in ONLY)]


def _rms_metrics(res, lift_deflection: float = math.inf) -> dict:
    """RMS ride of a drive; for an estimated-state run (x_est) also the RMS estimation error
    per state (est_x1..est_x4, over the drive; est_x3_road / est_x3_lifted split at the tyre
    deflection where the tyre leaves the road) and the bias estimates at the end."""
    x = res["x"][1:]
    acc = res["accel"]
    out = {"accel": float(np.sqrt(np.mean(acc * acc))),
           "tyre": float(np.sqrt(np.mean(x[:, 2] ** 2))),
           "travel": float(np.sqrt(np.mean(x[:, 0] ** 2))),
           "active_share": float(np.mean(res["strut_active"])),
           "valve_sat_share": float(np.mean(res["v_sat"]))}
    if "x_est" in res:
        truth = res["x"][:-1]            # x(k), the state the estimate x_hat(k) is of
        err = res["x_est"][:, :4] - truth
        rms = np.sqrt(np.mean(err ** 2, axis=0))
        out.update({f"est_x{i + 1}": float(rms[i]) for i in range(4)})
        lifted = truth[:, 2] >= lift_deflection
        for key, sel in (("est_x3_road", ~lifted), ("est_x3_lifted", lifted)):
            out[key] = float(np.sqrt(np.mean(err[sel, 2] ** 2))) if sel.any() else math.nan
        out["lifted_share"] = float(np.mean(lifted))
        out["bias_body_end"], out["bias_wheel_end"] = (float(v) for v in res["x_est"][-1, 4:6])
    return out


def is_event(spec: str) -> bool:
    """A bump or pothole road, not an ISO 8608 one."""
    return not spec.startswith("iso8608:")


def _job(args) -> tuple:
    pset, spec, run, controller, estimator, ship, draw = args
    import warnings
    from plant_sim.control import design
    from plant_sim.control.estimator import estimator_design
    from plant_sim.physics.params import load_params
    from plant_sim.physics.roads import from_spec
    from plant_sim.physics.quarter_car import static_tyre_deflection
    from plant_sim.sim.closed_loop import SENSOR_SEED, closed_loop
    params = load_params(pset)
    kw = {"controller_path": controller} if controller else {}
    cfg = None if run == "passive" else design.controller_config(params, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # sensor clips on potholes: counted in the run itself
        res = closed_loop(params, from_spec(spec), ship if run == BEFORE_RUN else run, cfg, estimator=(
            estimator_design(params, path=estimator) if estimator else None), sensor_seed=SENSOR_SEED + draw)
    return pset, spec, run, _rms_metrics(res, static_tyre_deflection(params.vehicle))


def _mean_of_draws(ms: list[dict]) -> dict:
    """One run's metrics over its noise draws: each the mean (RMS values averaged), plus
    accel_draws, the draws' own RMS accelerations."""
    out = {k: float(np.mean([m[k] for m in ms])) for k in ms[0]}
    if len(ms) > 1:
        out["accel_draws"] = [m["accel"] for m in ms]
    return out


def evaluate(sets=SETS, seeds=REPORT_SEEDS, runs=None, controller=None,
             workers=2, estimator=None, before=None, fresh_events=False, event_draws: int = 1) -> dict:
    """{(set, spec): {run: metrics}}; the passive car is the same vehicle in every set.
    controller / estimator: controller.toml / estimator.toml paths instead of the committed ones
    (the estimator's is used by the estimated-state runs). before: a controller.toml whose
    shipped controller is also driven, as run BEFORE_RUN (the same roads, the same code).
    event_draws: sensor-noise draws of the shipped runs (SHIP, BEFORE_RUN) on the event roads,
    their metrics the mean over the draws (_mean_of_draws)."""
    specs = roads(seeds, fresh_events)
    runs = runs or (SHIP, "failsafe", "lqr_ideal")
    if before:
        runs = tuple(runs) + (BEFORE_RUN,)

    def draws(s: str, r: str) -> range:
        return range(event_draws if is_event(s) and r in (SHIP, BEFORE_RUN) else 1)
    jobs = [(sets[0], s, "passive", None, None, SHIP, 0) for s in specs]
    jobs += [(p, s, r, before if r == BEFORE_RUN else controller, estimator, SHIP, d)
             for p in sets for s in specs for r in runs
             if not (r == "lqr_ideal" and p != sets[0])   # ideal force: the vehicle only, too
             for d in draws(s, r)]
    per_draw: dict = {}
    with ProcessPoolExecutor(max_workers=workers) as ex:
        for pset, spec, run, m in ex.map(_job, jobs, chunksize=2):
            per_draw.setdefault((spec, pset, run), []).append(m)
    out: dict = {}
    for (spec, pset, run), ms in per_draw.items():
        out.setdefault(spec, {})[(pset, run)] = _mean_of_draws(ms)
    table = {}
    for p in sets:
        for s in specs:
            d = out[s]
            row = {"passive": d[(sets[0], "passive")]}
            for r in runs:
                row[r] = d[(sets[0] if r == "lqr_ideal" else p, r)]
            table[(p, s)] = row
    return table


def verdicts(pset: str, spec: str, row: dict) -> dict:
    pas = row["passive"]
    v = {}
    if SHIP in row:
        t = row[SHIP]
        da, dt = t["accel"] / pas["accel"] - 1.0, t["tyre"] / pas["tyre"] - 1.0
        v.update(ship_accel=da, ship_tyre=dt, active_share=t["active_share"],
                 ship=bool(da <= 0.0 and dt <= SHIP_TYRE_MAX))
        if "accel_draws" in t:       # the noise draws' own accel vs passive (the verdict is the mean's)
            v["ship_accel_draws"] = [a / pas["accel"] - 1.0 for a in t["accel_draws"]]
        pc = None if v["ship"] else scorecard.passive_checks(pset, spec, da, dt, t["active_share"],
                                                             scorecard.default_targets())
        v["passive"] = bool(pc is not None and all(c["ok"] for c in pc))
        if "lqr_ideal" in row:
            red = 1.0 - row["lqr_ideal"]["accel"] / pas["accel"]
            v["lqr_accel"] = -red
            v["lqr_tyre"] = row["lqr_ideal"]["tyre"] / pas["tyre"] - 1.0
            v["share"] = (-da / red) if red > 0 else math.nan
            if pset == "authority":
                v["auth"] = bool(v["share"] >= AUTH_SHARE_MIN and dt <= SHIP_TYRE_MAX)
    if "failsafe" in row:
        f = row["failsafe"]
        fa, ft = f["accel"] / pas["accel"] - 1.0, f["tyre"] / pas["tyre"] - 1.0
        v.update(fs_accel=fa, fs_tyre=ft)
        kind = spec.split(":")
        if is_event(spec) or kind[1] in SAFE_CLASSES:
            v["safe"] = bool(abs(fa) <= SAFE_BAND and abs(ft) <= SAFE_BAND)
    return v


def _count(counts: dict, key_prefix: tuple, v: dict, keys=("ship", "auth", "safe")) -> None:
    """Tally the verdicts `keys` of one row into counts[key_prefix + (key,)] = [met, rows, passive]
    (passive: ship rows not met that are passive roads ridden passive)."""
    for key in keys:
        if key in v:
            c = counts.setdefault(key_prefix + (key,), [0, 0, 0])
            c[0] += int(v[key])
            c[1] += 1
            c[2] += int(key == "ship" and v.get("passive", False))


def _tally(key: str, c) -> str:
    ok, n, pas = c
    return (f"met on {ok} of {n} rows" if key != "ship" else
            f"met on {ok}, passive on {pas}, NOT met on {n - ok - pas} of {n} rows")


def compare(table: dict) -> str:
    """Before (BEFORE_RUN) and after (SHIP) side by side, every row whose ship or auth verdict is
    not met in either, accel and tyre vs passive to 0.01 %."""
    counts: dict = {}
    body = []
    for (p, s), row in table.items():
        v_after = verdicts(p, s, row)
        v_before = verdicts(p, s, dict(row, **{SHIP: row[BEFORE_RUN]}))
        for tag, v in (("before", v_before), ("after", v_after)):
            _count(counts, (p, tag), v, ("ship", "auth"))
        if all(v.get(k, True) for v in (v_before, v_after) for k in ("ship", "auth")):
            continue
        cell = lambda v: (f"{100 * v['ship_accel']:+11.2f}% {100 * v['ship_tyre']:+6.2f}% "
                          f"{_ship_mark(v):>8s} {_mark(v.get('auth')):>8s}")
        body.append(f"{p:<10s} {s:<28s} | {cell(v_before)} | {cell(v_after)}")
    hdr = (f"{'set':<10s} {'road':<28s} | {'before accel':>12s} {'tyre':>7s} {'ship':>8s} {'auth':>8s} "
           f"| {'after accel':>11s} {'tyre':>7s} {'ship':>8s} {'auth':>8s}")
    lines = [hdr, "-" * len(hdr), *body, ""]
    for p in dict.fromkeys(p for p, _ in table):
        for key in ("ship", "auth"):
            if (p, "before", key) in counts:
                (b, n, bp), (a, _, ap) = counts[(p, "before", key)], counts[(p, "after", key)]
                lines.append(f"{p:<10s} {key:<5s} met on {b} -> {a} of {n} rows (before -> after)"
                             + (f", passive {bp} -> {ap}" if key == "ship" else ""))
    return "\n".join(lines)


def _mark(ok) -> str:
    return "-" if ok is None else ("met" if ok else "NOT met")


def _ship_mark(v: dict) -> str:
    """met / passive / NOT met of the ship verdict."""
    return "passive" if v.get("passive") else _mark(v.get("ship"))


def render(table: dict) -> str:
    hdr = (f"{'set':<10s} {'road':<28s} {SHIP + ' accel':>9s} {'tyre':>7s} {'active':>6s} {'ship':>8s} "
           f"{'LQR acc':>8s} {'share':>6s} {'auth':>8s} {'fs accel':>8s} {'fs tyre':>7s} {'safe':>8s}")
    lines = [hdr, "-" * len(hdr)]
    counts: dict = {}
    for (p, s), row in table.items():
        v = verdicts(p, s, row)
        _count(counts, (p,), v)
        share = (f"{100 * v['share']:.0f}%" if "share" in v and not math.isnan(v["share"]) else "-")
        pct = lambda k: f"{100 * v[k]:+.1f}%" if k in v and not math.isnan(v[k]) else "-"
        lines.append(f"{p:<10s} {s:<28s} {pct('ship_accel'):>9s} {pct('ship_tyre'):>7s} "
                     f"{v.get('active_share', math.nan):6.2f} {_ship_mark(v):>8s} "
                     f"{pct('lqr_accel'):>8s} "
                     f"{share:>6s} "
                     f"{_mark(v.get('auth')):>8s} {pct('fs_accel'):>8s} {pct('fs_tyre'):>7s} "
                     f"{_mark(v.get('safe')):>8s}"
                     + ("  (passive path)" if v.get("ship") is False and not v.get("passive")
                        and v["active_share"] < 0.05 else "")
                     + (f"  draws {_span(v['ship_accel_draws'], '{:+.2f}')} %" if "ship_accel_draws" in v else ""))
    lines.append("")
    for (p, key), c in counts.items():
        lines.append(f"{p:<10s} {key:<5s} {_tally(key, c)}")
    lines.append("passive: not met, counted apart: a road where no always-active scaled-gain LQR beat the "
                 "passive car on the tuning seeds (ride_targets.toml [passive.roads]) and the sizing check "
                 "predicts the actuator cannot deliver; the ECU rode it >= 95 % passive within the open "
                 "bypass's bound (linear passive car with bs + Ap^2 kas/(L+Lb)), tyre <= +15 %")
    lines.append("(passive path): NOT met, the scheduler rode >= 95 % of the drive on the open bypass but "
                 "the row fails one of those (not a passive road, or above the bound)")
    return "\n".join(lines)


def _span(vals, fmt="{:+.1f}") -> str:
    """min..max of a list of fractions in percent points, one number when they round alike."""
    lo, hi = fmt.format(100 * min(vals)), fmt.format(100 * max(vals))
    return lo if lo == hi else f"{lo}..{hi}"


def by_class(table: dict, verdict) -> dict:
    """{(set, road class or "events"): {speed or event spec: [verdict(set, spec, row), ...]}}: the
    docs tables' grouping (one column per speed, the road seeds within it)."""
    rows: dict = {}
    for (p, s), row in table.items():
        kind = s.split(":")
        key = (p, "events" if is_event(s) else kind[1])
        rows.setdefault(key, {}).setdefault(s if is_event(s) else kind[2], []).append(
            verdict(p, s, row))
    return rows


def class_name(cls: str, by: dict) -> str:
    """A docs table's road cell: "C 10/20/30", or the events as "bump 10, pothole 20"."""
    return (f"{cls} {'/'.join(by)}" if cls != "events"
            else ", ".join(f"{k.split(':')[0]} {k.split(':')[3]}" for k in by))


def markdown(table: dict) -> str:
    """The table of docs/control-law.md ("Ride matrix on untuned roads"): per set and road class,
    min..max over the road seeds at each speed; the events one value each."""
    out = [f"| set | road | {SHIP} accel | {SHIP} tyre (max) | active | ship | share | auth | failsafe accel / tyre |",
           "|---|---|---|---|---|---|---|---|---|"]
    for (p, cls), by in by_class(table, verdicts).items():
        cols = list(by.values())
        name = class_name(cls, by)
        acc = " / ".join(_span([v["ship_accel"] for v in c]) for c in cols) + " %"
        tyre = " / ".join(f"{100 * max(v['ship_tyre'] for v in c):+.1f}" for c in cols) + " %"
        act = " / ".join(f"{np.mean([v['active_share'] for v in c]):.2f}" for c in cols)
        ship = " / ".join(str(sum(v["ship"] for v in c))
                          + (f" (+{n}p)" if (n := sum(v["passive"] for v in c)) else "") for c in cols)
        shares = [[v["share"] for v in c if not math.isnan(v.get("share", math.nan))] for c in cols]
        share = " / ".join(_span(x, "{:.0f}") if x else "-" for x in shares) + " %"
        auth = (" / ".join(str(sum(v["auth"] for v in c)) for c in cols) if p == "authority" else "-")
        fs = [v for c in cols for v in c]
        fsa = f"{_span([v['fs_accel'] for v in fs])} / {_span([v['fs_tyre'] for v in fs])} %"
        out.append(f"| {p} | {name} | {acc} | {tyre} | {act} | {ship} | {share} | {auth} | {fsa} |")
    return "\n".join(out)


def main(argv=None) -> int:
    global ONLY, SHIP
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", nargs="+", default=list(SETS))
    ap.add_argument("--seeds", nargs="+", type=int, default=list(REPORT_SEEDS))
    ap.add_argument("--controller", help="controller.toml to use instead of the committed one")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--ship", choices=SHIPS, default=SHIP,
                    help="the shipped controller's run: lqg_fx, the ECU's path (default); tdc, the "
                         "same law on the full state")
    ap.add_argument("--runs", nargs="+", default=None,
                    help="runs besides passive (default: the --ship run, failsafe, lqr_ideal; "
                         "tuning: the --ship run alone)")
    ap.add_argument("--json", help="also write the rows as JSON")
    ap.add_argument("--markdown", help="also write the docs' per-class table (Markdown) here")
    ap.add_argument("--only", nargs="+", default=[], help="road-spec substrings to keep (tuning)")
    ap.add_argument("--before", help="controller.toml of a 'before' shipped controller: also print "
                                     "the rows not met before or after, side by side")
    ap.add_argument("--event-draws", type=int, default=EVENT_NOISE_DRAWS,
                    help="sensor-noise draws of the shipped run on each event road, scored on their mean "
                         f"(default {EVENT_NOISE_DRAWS}; 1: the single default draw)")
    ap.add_argument("--fresh-events", action="store_true",
                    help=f"add the event roads no choice was made on: {', '.join(FRESH_EVENTS)}")
    a = ap.parse_args(argv)
    if a.event_draws < 1:
        ap.error(f"--event-draws {a.event_draws}: at least 1")
    ONLY = tuple(a.only)
    SHIP = a.ship
    used = sorted(set(a.seeds) & set(TUNING_SEEDS))
    print(f"ride matrix: sets {a.sets}, road seeds {a.seeds}, shipped controller {SHIP}"
          + (f" (TUNING seeds {used}: not an evaluation)" if used else " (untuned)")
          + f", event rows on the mean of {a.event_draws} sensor-noise draw(s)", flush=True)
    table = evaluate(tuple(a.sets), tuple(a.seeds), runs=tuple(a.runs) if a.runs else None, controller=a.controller,
                     workers=a.workers, before=a.before, fresh_events=a.fresh_events, event_draws=a.event_draws)
    print(render(table))
    if a.before:
        print(f"\nbefore ({a.before}) / after ({a.controller or 'committed controller.toml'}), "
              "rows not met in either:")
        print(compare(table))
    if a.markdown:
        Path(a.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(a.markdown).write_text(markdown(table) + "\n")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        rows = [{"set": p, "road": s, **verdicts(p, s, row), "runs": row} for (p, s), row in table.items()]
        Path(a.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
