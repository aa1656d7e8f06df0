#!/usr/bin/env python3
"""Benchmark (not a test): CPU time of a 10 s ISO 8608 class C drive at 20 m/s, 1 kHz, with the full
nonlinear plant (hydraulic actuator, seed set), beside a naive solve_ivp plant (one solve_ivp call
per 1 ms step with the inputs held, the same model via plant.reference_rhs) in the same run.

The valve command is a simple skyhook-like law on the measured body velocity so the drive exercises
valve reversals and saturation the way a closed loop does; reading the state each step is part of
the timed loop.

    .venv/bin/python scripts/bench_plant.py [--params seed] [--road iso8608:C:20:10:1]
        [--baseline LSODA|Radau|BDF|RK45] [--baseline-rtol 1e-6]
"""
from __future__ import annotations

import os

# "One core": BLAS threads would only add spin/contention to the tiny matrices here (and
# process_time counts every thread). Must be set before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from plant_sim.evaluation.bench import load_targets  # noqa: E402
from plant_sim.physics.params import load_params  # noqa: E402
from plant_sim.physics.plant import Plant, reference_rhs  # noqa: E402
from plant_sim.physics.roads import from_spec  # noqa: E402

SKYHOOK_V_PER_MPS = 40.0  # V per m/s of body velocity: saturates the valve on class C peaks
DT = 1e-3  # s, plant/ECU sample period


def drive_plant(params, road, actuator="hydraulic"):
    """Timed from before the Plant is built: the cost includes discretising its modes."""
    t0 = time.process_time()
    plant = Plant(params, DT, actuator=actuator)
    v_max = params.actuator.v_max
    traj = np.empty((len(road), 5))
    zrd = road.zr_dot.tolist()
    for k in range(len(zrd)):
        x2 = plant.state[1]
        u = min(max(-SKYHOOK_V_PER_MPS * x2, -v_max), v_max)
        plant.step(u, zrd[k])
        x1, x2, x3, x4 = plant.state
        traj[k] = (x1, x2, x3, x4, plant.p_load)
    cpu = time.process_time() - t0
    return cpu, traj, plant.events


def drive_solve_ivp(params, road, method, rtol):
    v_max = params.actuator.v_max
    atol = [1e-9, 1e-8, 1e-10, 1e-8, 1e2]  # m, m/s, m, m/s, Pa: well below the signal resolutions
    s = np.zeros(5)
    traj = np.empty((len(road), 5))
    t0 = time.process_time()
    for k, z in enumerate(road.zr_dot):
        u = min(max(-SKYHOOK_V_PER_MPS * s[1], -v_max), v_max)
        sol = solve_ivp(lambda t, y: reference_rhs(params, "hydraulic", y, u, z), (0.0, DT), s,
                        method=method, rtol=rtol, atol=atol)
        s = sol.y[:, -1]
        traj[k] = s
    cpu = time.process_time() - t0
    return cpu, traj


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", default="seed")
    ap.add_argument("--road", default="iso8608:C:20:10:1")
    ap.add_argument("--baseline", default="LSODA", choices=["LSODA", "Radau", "BDF", "RK45"])
    ap.add_argument("--baseline-rtol", type=float, default=1e-6)
    args = ap.parse_args()

    params = load_params(args.params)
    road = from_spec(args.road, DT)
    duration = len(road) * DT
    print(f"drive: {args.road} ({duration:g} s, {len(road)} steps at {DT * 1e3:g} ms), "
          f"params {params.name}")

    cpu, traj, events = drive_plant(params, road)
    cpu_i, _, _ = drive_plant(params, road, actuator="ideal")
    print(f"Plant (hydraulic, exponential integrator): {cpu:8.3f} s CPU   "
          f"real-time factor {duration / cpu:7.1f}x   events {events}")
    print(f"Plant (ideal force):                       {cpu_i:8.3f} s CPU   "
          f"real-time factor {duration / cpu_i:7.1f}x")
    cpu_b, traj_b = drive_solve_ivp(params, road, args.baseline, args.baseline_rtol)
    print(f"naive solve_ivp ({args.baseline}, rtol {args.baseline_rtol:g}, per step):"
          f" {cpu_b:8.3f} s CPU   real-time factor {duration / cpu_b:7.2f}x")
    print(f"speed-up over the baseline: {cpu_b / cpu:.0f}x")
    scale = np.abs(traj_b).max(axis=0)
    diff = np.abs(traj - traj_b).max(axis=0) / scale
    names = ["x1", "x2", "x3", "x4", "Pl"]
    print("max |Plant - baseline| / max |baseline|: "
          + "  ".join(f"{n} {d:.1e}" for n, d in zip(names, diff)))
    target = load_targets().plant_rtf_min
    ok = duration / cpu >= target
    print(f"target >= {target:g}x real time: {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
