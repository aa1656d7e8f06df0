#!/usr/bin/env python3
"""Passive roads: where no active law of the LQR family through the installed actuator beats the
passive car (the list of plant_sim/sim/ride_targets.toml [passive.roads]).

    .venv/bin/python scripts/passive_roads.py                          # seed and low_leak, B-D
    .venv/bin/python scripts/passive_roads.py --sets seed --roads C:20 D:30 --scales 0.1 1 3

Per set, ISO 8608 road (class:speed, 10 s) and road seed (the tuning seeds 1-5): the passive car,
the law always active (scheduler off: the bypass shut the whole drive) on the full state (run
`tdc`: the true state, the best case of the ECU's estimate) with the LQR gain K scaled by each
factor, and the shipped controller as it is (`lqg_fx`, the ECU's path, scheduler on: a mix of
active and passive periods). A road is passive when none of them rides below the passive car in
RMS sprung acceleration on any seed; the printed TOML lines are the roads that are. Each row
prints the accel change vs passive per scale and of the shipped one. Golden model: ~1 s a drive.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from plant_sim.control import design  # noqa: E402
from plant_sim.physics.params import load_params  # noqa: E402
from plant_sim.physics.roads import from_spec  # noqa: E402
from plant_sim.sim.closed_loop import closed_loop  # noqa: E402

SETS = ("seed", "low_leak")
ROADS = tuple(f"{c}:{v}" for c in "BCD" for v in (10, 20, 30))
SCALES = (0.05, 0.1, 0.2, 0.5, 1.0, 1.5, 2.0, 3.0)
TUNING_SEEDS = (1, 2, 3, 4, 5)
RUN = "tdc"
SHIP = "lqg_fx"


def _accel(res: dict) -> float:
    return float(np.sqrt(np.mean(res["accel"] ** 2)))


def study(pset: str, road: str, seeds, scales) -> dict[int, dict[str, float]]:
    """{seed: {scale or SHIP: accel change vs passive}}: the always-active law per scale, the
    shipped controller."""
    p = load_params(pset)
    base = design.controller_config(p)
    out: dict[int, dict[float, float]] = {}
    for s in seeds:
        spec = f"iso8608:{road}:10:{s}"
        a0 = _accel(closed_loop(p, from_spec(spec), "passive"))
        out[s] = {SHIP: _accel(closed_loop(p, from_spec(spec), SHIP, base)) / a0 - 1.0}
        for k in scales:
            cfg = dict(base, K=[k * x for x in base["K"]], sched_enabled=False)
            out[s][f"{k:g}"] = _accel(closed_loop(p, from_spec(spec), RUN, cfg)) / a0 - 1.0
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", nargs="+", default=list(SETS))
    ap.add_argument("--roads", nargs="+", default=list(ROADS), help="CLASS:SPEED, e.g. C:20")
    ap.add_argument("--scales", nargs="*", type=float, default=list(SCALES),
                    help="K factors of the always-active law (none: the shipped controller only)")
    ap.add_argument("--seeds", nargs="+", type=int, default=list(TUNING_SEEDS))
    a = ap.parse_args(argv)
    passive: dict[str, list[str]] = {}
    warnings.simplefilter("ignore")          # sensor clips on rough roads: counted in the run itself
    for pset in a.sets:
        for road in a.roads:
            res = study(pset, road.upper(), a.seeds, a.scales)
            best = {s: min(r.values()) for s, r in res.items()}
            for s, r in res.items():
                print(f"{pset:<9s} {road:<5s} seed {s}: " + " ".join(f"{k}:{100 * v:+.2f}" for k, v in r.items())
                      + f"  best {100 * best[s]:+.2f} %", flush=True)
            if all(b > 0.0 for b in best.values()):
                passive.setdefault(pset, []).append(road.upper())
    print("\n[passive.roads]")
    for pset, rs in passive.items():
        print(f"{pset} = [{', '.join(repr(r).replace(chr(39), chr(34)) for r in rs)}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
