"""The ideal-force LQR's accel/tyre pair on roads no weight choice was made on, and its front.

    python -m plant_sim.control.weight_study [--study FILE] [--seeds tune|report|previous]
                                             [--weights current|front] [--jobs J] [--out F.json]

For every road ISO 8608 <class> x <speed> x <seed> of the study file
(plant_sim/control/tuning/lqr_study.toml) it drives the passive car and the ideal-force LQR
(plant_sim.sim.closed_loop, runs `passive` / `lqr_ideal`, the make-sim sensors) and scores the
LQR's RMS sprung acceleration and RMS tyre deflection against the passive car on the same road.
`--weights current` scores lqr_weights.toml; `front` every weight set of the study's [front]
grid. Per weight set: the worst (largest) accel change, the worst tyre change, the mean accel
change, and the roads that miss either limit. Which seeds a choice was made on is the study
file's business (tune_seeds); report_seeds are only ever reported.
"""
from __future__ import annotations

import itertools
import json
import sys
import warnings
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from plant_sim import console
from plant_sim.datafile import load_toml
from plant_sim.control import design
from plant_sim.paths import TUNING_DIR
from plant_sim.physics.params import load_params
from plant_sim.physics.roads import from_spec
from plant_sim.sim import closed_loop as sim

STUDY_FILE = TUNING_DIR / "lqr_study.toml"
SEED_SETS = ("previous", "tune", "report")


class StudyError(ValueError):
    """The study file is unusable (named key)."""


@dataclass(frozen=True)
class Study:
    accel_change_max: float
    tyre_change_max: float
    classes: tuple[str, ...]
    speeds: tuple[float, ...]
    duration_s: float
    sensor_seed: int
    seeds: dict[str, tuple[int, ...]]
    front: tuple[tuple[float, float, float, float], ...]

    def roads(self, which: str) -> list[str]:
        return [f"iso8608:{c}:{v:g}:{self.duration_s:g}:{s}"
                for c in self.classes for v in self.speeds for s in self.seeds[which]]


def load_study(path: Path = STUDY_FILE) -> Study:
    def build(d: dict[str, Any]) -> Study:
        t, r, f = d["target"], d["roads"], d["front"]
        front = tuple((float(f["rho1"]), float(f["rho2"]), float(a), float(b))
                      for a, b in itertools.product(f["rho3"], f["rho4"]))
        return Study(float(t["accel_change_max"]), float(t["tyre_change_max"]),
                     tuple(str(c) for c in r["classes"]), tuple(float(v) for v in r["speeds_mps"]),
                     float(r["duration_s"]), int(r["sensor_seed"]),
                     {k: tuple(int(s) for s in r[f"{k}_seeds"]) for k in SEED_SETS}, front)
    return load_toml(path, build, StudyError)


def gain(rho: Sequence[float]) -> list[float]:
    p = load_params("seed")                 # the vehicle is the same in every parameter set
    A, B, _ = design._abl(p.vehicle)
    K, _ = design.lqr_gain(A, B, list(rho), float(p.vehicle.ms))
    return [float(k) for k in K]


def _job(args: tuple[str, str, list[float] | None, int]) -> dict[str, float]:
    spec, run, K, sensor_seed = args
    p = load_params("seed")
    cfg = None
    if run != "passive":
        cfg = dict(design.controller_config(p), K=K)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = sim.run_metrics(p, sim.closed_loop(p, from_spec(spec), run, cfg, sensor_seed=sensor_seed))
    return dict(accel=m["rms_sprung_accel"], tyre=m["rms_tire_deflection"])


def evaluate(study: Study, which: str, weight_sets: Sequence[Sequence[float]], jobs: int = 1,
             passive_cache: Path | None = None) -> dict[str, Any]:
    """passive_cache: JSON file of passive drives ({road spec: {accel, tyre}}, sensor seed in the
    key) read and extended, so that a second weight set does not drive the passive car again."""
    roads = study.roads(which)
    cache = json.loads(passive_cache.read_text()) if passive_cache and passive_cache.exists() else {}
    key = lambda s: f"{s}@{study.sensor_seed}"
    todo = [s for s in roads if key(s) not in cache]
    items: list[tuple[str, str, list[float] | None, int]] = [(s, "passive", None, study.sensor_seed) for s in todo]
    Ks = [gain(w) for w in weight_sets]
    items += [(s, "lqr_ideal", K, study.sensor_seed) for K in Ks for s in roads]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            res = list(ex.map(_job, items, chunksize=4))
    else:
        res = [_job(it) for it in items]
    cache.update({key(s): m for s, m in zip(todo, res[:len(todo)])})
    if passive_cache:
        passive_cache.write_text(json.dumps(cache) + "\n")
    res = [cache[key(s)] for s in roads] + res[len(todo):]
    pas = dict(zip(roads, res[:len(roads)]))
    scored = []
    for i, w in enumerate(weight_sets):
        rr = res[len(roads) * (i + 1):len(roads) * (i + 2)]
        per = {s: dict(accel_change=m["accel"] / pas[s]["accel"] - 1.0,
                       tyre_change=m["tyre"] / pas[s]["tyre"] - 1.0) for s, m in zip(roads, rr)}
        scored.append(score(study, w, Ks[i], per))
    return dict(seeds=which, seed_list=list(study.seeds[which]), roads=len(roads), weight_sets=scored)


def score(study: Study, rho: Sequence[float], K: list[float],
          per: dict[str, dict[str, float]]) -> dict[str, Any]:
    a = np.array([v["accel_change"] for v in per.values()])
    t = np.array([v["tyre_change"] for v in per.values()])
    miss_a = [s for s, v in per.items() if v["accel_change"] > study.accel_change_max]
    miss_t = [s for s, v in per.items() if v["tyre_change"] > study.tyre_change_max]
    by: dict[str, list[dict[str, float]]] = {}
    for s, v in per.items():
        key = ":".join(s.split(":")[1:3])
        by.setdefault(key, []).append(v)
    return dict(rho=list(rho), K=K, worst_accel_change=float(a.max()), mean_accel_change=float(a.mean()),
                worst_tyre_change=float(t.max()), mean_tyre_change=float(t.mean()),
                misses_accel=miss_a, misses_tyre=miss_t,
                met=not miss_a and not miss_t,
                by_class_speed={k: dict(worst_accel_change=max(x["accel_change"] for x in v),
                                        worst_tyre_change=max(x["tyre_change"] for x in v))
                                for k, v in by.items()},
                per_road=per)


def front(weight_sets: list[dict]) -> list[dict]:
    """The Pareto-optimal weight sets: none other has both a smaller worst tyre change and a
    smaller (more negative) mean accel change. Sorted by worst tyre change."""
    out = []
    for w in weight_sets:
        dominated = any(o["worst_tyre_change"] <= w["worst_tyre_change"]
                        and o["mean_accel_change"] <= w["mean_accel_change"]
                        and (o["worst_tyre_change"], o["mean_accel_change"])
                        != (w["worst_tyre_change"], w["mean_accel_change"]) for o in weight_sets)
        if not dominated:
            out.append(w)
    return sorted(out, key=lambda w: w["worst_tyre_change"])


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim weights",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--study", default=str(STUDY_FILE))
    ap.add_argument("--seeds", choices=SEED_SETS, default="report")
    ap.add_argument("--weights", choices=("current", "front"), default="current")
    ap.add_argument("--rho", help="explicit weight set(s) 'r1,r2,r3,r4[;...]' instead of --weights")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", help="write the full result (per road) as JSON here")
    ap.add_argument("--passive-cache", help="JSON cache of the passive drives (read and extended)")
    ap.add_argument("--rescore", metavar="JSON", help="print a saved --out result again instead of driving")
    a = ap.parse_args(argv)
    try:
        st = load_study(Path(a.study))
        if a.rho:
            ws = [tuple(float(x) for x in grp.split(",")) for grp in a.rho.split(";")]
        elif a.weights == "current":
            ws = [tuple(design.load_weights())]
        else:
            ws = list(st.front)
    except (StudyError, design.DesignError, ValueError, OSError) as e:
        print(f"weight_study: error: {e}", file=sys.stderr)
        return 2
    if a.rescore:      # print a saved result again (no drives)
        res = json.loads(Path(a.rescore).read_text())
    else:
        res = evaluate(st, a.seeds, ws, a.jobs, Path(a.passive_cache) if a.passive_cache else None)
    print(f"{res['seeds']} seeds {res['seed_list']}, {res['roads']} roads "
          f"(ISO 8608 {''.join(st.classes)} x {', '.join(f'{v:g}' for v in st.speeds)} m/s, "
          f"{st.duration_s:g} s); target accel <= {100 * st.accel_change_max:+.0f} %, "
          f"tyre <= {100 * st.tyre_change_max:+.0f} %")
    res["front"] = [w["rho"] for w in front(res["weight_sets"])]
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    on_front = {tuple(r) for r in res["front"]}
    for w in res["weight_sets"]:
        print(f"  {'*' if tuple(w['rho']) in on_front else ' '} rho={w['rho']}: accel worst {100 * w['worst_accel_change']:+.1f} % mean "
              f"{100 * w['mean_accel_change']:+.1f} %; tyre worst {100 * w['worst_tyre_change']:+.1f} % mean "
              f"{100 * w['mean_tyre_change']:+.1f} %; misses accel {len(w['misses_accel'])}, tyre "
              f"{len(w['misses_tyre'])} of {res['roads']}, both met on "
              f"{res['roads'] - len(set(w['misses_accel']) | set(w['misses_tyre']))} -> {'met' if w['met'] else 'NOT met'}")
    print("  * on the front (worst tyre change vs mean accel change)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
