#!/usr/bin/env python3
"""Road-step signals: what the ECU measures on ISO 8608 roads and at a pothole's edge.

    .venv/bin/python scripts/step_signals.py                       # tuning seeds 1-5, every set
    .venv/bin/python scripts/step_signals.py --sets low_leak --seeds 1 2

The candidates for the scheduler's road-step detector that the strut's sensors give (issue 17):
the wheel accelerometer's reading a_w (CHS_WheelAccel), its change per period, the estimator's
innovation on the wheel accelerometer and on travel (est.c innovation(), de-lagged reading minus
prediction), the travel rate (CHS_Travel per period), and the estimated tyre deflection's change
per period (today's detector). Drives: the ECU's path in golden models (bit-exact fixed-point
estimate, golden law with the shipped controller.toml), strut sensor seed 7. Per road the extremes
after the first SETTLE periods; per event also the values over the edge period and the DETECT_PERIODS
after it (the window in which a detector must trip to open the bypass on time).
A detector separates when every event's value lies beyond every ISO road's of the same sign.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from plant_sim.control import design  # noqa: E402
from plant_sim.control.estimator import estimator_design  # noqa: E402
from plant_sim.control.lqg import FixedLqgController  # noqa: E402
from plant_sim.evaluation.loops import SETTLE  # noqa: E402
from plant_sim.physics.params import load_params  # noqa: E402
from plant_sim.physics.roads import event_start, from_spec  # noqa: E402
from plant_sim.physics.sensors import StrutMeasurement  # noqa: E402
from plant_sim.sim.closed_loop import closed_loop  # noqa: E402
import ride_matrix  # noqa: E402  (scripts/: the road grid, ISO 8608 classes x speeds and the events)

SETS = ride_matrix.SETS
TUNING_SEEDS = (1, 2, 3, 4, 5)
STEP_ROADS = ("iso8608", "pothole")   # the ride matrix's roads of these kinds: a step is a pothole's edge
DETECT_PERIODS = 2        # tests/python/test_eval_fxcore.py: passive within 2 periods of the edge
SIGNALS = ("a_w", "da_w", "e_w", "e_t", "dtravel", "dx3_hat")
UNITS = {"a_w": "m/s2", "da_w": "m/s2", "e_w": "m/s2", "e_t": "mm", "dtravel": "mm", "dx3_hat": "mm"}
Q16 = 65536.0
MM = 1e3


class _Recording:
    """The ECU's path (FixedLqgController) keeping each step's estimator innovation [wheel,
    travel] (sensor counts) and estimated tyre deflection (m); the rest (reads_strut, the law's
    flags) is the path's."""

    def __init__(self, path: FixedLqgController) -> None:
        self.path = path
        self.innov: list[tuple[float, float]] = []
        self.x3: list[float] = []

    def __getattr__(self, name: str) -> object:
        return getattr(self.path, name)

    def step_strut(self, meas: StrutMeasurement) -> tuple[float, float]:
        out = self.path.step_strut(meas)
        e = self.path.fixed.innovation
        self.innov.append((e[1] / Q16, e[2] / Q16))
        self.x3.append(float(self.path.x_in[2]))
        return out


def _signals(pset: str, spec: str) -> dict[str, np.ndarray]:
    p = load_params(pset)
    cfg = design.controller_config(p)
    ctl = _Recording(FixedLqgController(dict(cfg, mode="tdc"), estimator_design(p), p))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # sensor clips: part of what the ECU reads
        res = closed_loop(p, from_spec(spec), "ecu_path", cfg, controller=ctl)
    s = p.strut_sensors
    y = res["strut_meas"]
    e = np.asarray(ctl.innov)
    a_w = y[:, 1]
    return {"a_w": a_w, "da_w": np.diff(a_w, prepend=a_w[0]),
            "e_w": e[:, 0] * s.wheel_accel_lsb, "e_t": e[:, 1] * s.height_lsb * MM,
            "dtravel": np.diff(y[:, 2], prepend=y[0, 2]) * MM,
            "dx3_hat": np.diff(ctl.x3, prepend=ctl.x3[0]) * MM}


def _job(args: tuple[str, str]) -> tuple[str, str, dict[str, tuple[float, float]]]:
    pset, spec = args
    sig = _signals(pset, spec)
    road = from_spec(spec)
    start = event_start(road)
    if start is None:
        sel = slice(SETTLE, None)
    else:
        k = int(round(start / road.dt))
        sel = slice(k, k + DETECT_PERIODS + 1)
    return pset, spec, {n: (float(np.min(v[sel])), float(np.max(v[sel]))) for n, v in sig.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", nargs="+", default=list(SETS), choices=SETS)
    ap.add_argument("--seeds", nargs="+", type=int, default=list(TUNING_SEEDS))
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    roads = [r for r in ride_matrix.roads(a.seeds) if r.split(":")[0] in STEP_ROADS]
    jobs = [(p, r) for p in a.sets for r in roads]
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        res = list(ex.map(_job, jobs, chunksize=2))
    print(f"road-step signals, road seeds {a.seeds}; ISO rows: extremes over the seeds after "
          f"{SETTLE} periods; events: the edge period and {DETECT_PERIODS} after it")
    print(f"{'set':<10s} {'road':<26s} " + " ".join(f"{n + ' ' + UNITS[n]:>19s}" for n in SIGNALS))
    for pset in a.sets:
        rows: dict[str, list[dict[str, tuple[float, float]]]] = {}
        for p, spec, ext in res:
            if p == pset:
                key = ":".join(spec.split(":")[:3]) if spec.startswith("iso8608") else spec
                rows.setdefault(key, []).append(ext)
        for key, exts in rows.items():
            cells = []
            for n in SIGNALS:
                lo, hi = min(x[n][0] for x in exts), max(x[n][1] for x in exts)
                cells.append(f"{lo:+9.1f} {hi:+9.1f}")
            print(f"{pset:<10s} {key:<26s} " + " ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
