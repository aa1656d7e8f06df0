#!/usr/bin/env python3
"""Throughput of the evaluation's sweep on 1 vs 2 Dask workers, side by side in one run.

A benchmark, not a test: it prints numbers. The same full-form sweep cases (plant_sim.evaluation
jobs.case, parameter set seed) run on a LocalCluster of 1 worker and one of 2, alternately, each
rep with an empty store (nothing is read back); every cluster first runs one warm-up case per
worker (library hand-over, design) that is not timed. Prints cases/s per rep, the medians, their
ratio (target >= 1.8x on 2 cores), the workers' CPU time per case and the load average before and
after, since the machine is shared.

    .venv/bin/python scripts/bench_eval_workers.py [--cases 24] [--reps 3] [--workers 1,2]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from plant_sim.evaluation import box, cluster, jobs, run, store as S, uncertainty as U

PSET = "seed"


def _worker_cpu_s(runner) -> float:
    """CPU seconds used so far by all the cluster's worker processes together."""
    return sum(runner.client.run(time.process_time).values())


def measure(n_workers, libs, salts, items, warm):
    """(cases/s wall, worker CPU s per case) of `items` on a fresh LocalCluster."""
    with tempfile.TemporaryDirectory() as tmp:
        runner = cluster.open_runner(S.Store(Path(tmp)), libs, workers=n_workers, quiet=True)
        try:
            ev = run.Evaluation(run.FULL, runner, salts, quiet=True)
            ev.map(jobs.case, PSET, warm[:n_workers], None)
            c0, t0 = _worker_cpu_s(runner), time.perf_counter()
            ev.map(jobs.case, PSET, items, None)
            wall = time.perf_counter() - t0
            return len(items) / wall, (_worker_cpu_s(runner) - c0) / len(items)
        finally:
            runner.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=24, help="timed sweep cases per rep")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts, alternated")
    a = ap.parse_args(argv)
    counts = [int(w) for w in a.workers.split(",")]
    opts = run.FULL
    libs, _ = run.build_libraries((PSET,))
    salts = {PSET: S.code_hash() + S.set_hash(PSET, libs)}
    # PI gains from the CI form's tuning (in this process): any stable gains time the same
    with tempfile.TemporaryDirectory() as tmp:
        serial = cluster.SerialRunner(S.Store(Path(tmp)), quiet=True)
        t = run.pi_tuning(run.Evaluation(run.CI, serial, salts, quiet=True), PSET)
    gains = (t["kp_V_per_N"], t["ki_V_per_Ns"])
    road = run.sweep_roads(opts)[0]
    cases = box.sample_cases(a.cases + max(counts))
    warm = [(dict(U.NOMINAL, index=-2 - i), gains, road, opts["probe_s"]) for i in range(max(counts))]
    items = [(c, gains, road, opts["probe_s"]) for c in cases[:a.cases]]
    load0 = os.getloadavg()
    rates = {w: [] for w in counts}
    cpu = {w: [] for w in counts}
    for rep in range(a.reps):
        for w in counts:
            r, c = measure(w, libs, salts, items, warm)
            rates[w].append(r)
            cpu[w].append(c)
            print(f"rep {rep + 1}: {w} worker(s): {a.cases} full-form cases at {r:.3f} cases/s, "
                  f"{c:.2f} worker CPU s per case", flush=True)
    load1 = os.getloadavg()
    print(f"\nsweep throughput, {a.cases} full-form cases ({opts['sweep_s']:g} s drives, 5 loops, 4 probes) "
          f"per rep, {a.reps} reps alternated, on {os.cpu_count()} cores")
    base = statistics.median(rates[counts[0]])
    for w in counts:
        med = statistics.median(rates[w])
        print(f"  {w} worker(s): median {med:.3f} cases/s ({1.0 / med:.2f} s per case)  "
              f"x{med / base:.2f} of {counts[0]} worker(s)   reps: " + ", ".join(f"{r:.3f}" for r in rates[w])
              + f"   worker CPU per case: median {statistics.median(cpu[w]):.2f} s")
    print("  (the same CPU per case on 1 and 2 workers: the cluster costs no CPU per case, and a wall ratio "
          "below 2x comes from CPU the workers did not get - other load - or the batch's tail)")
    print(f"  load average (1/5/15 min) before {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, "
          f"after {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
