#!/usr/bin/env python3
"""HIL benchmarks (not timed tests): lockstep speed, real-time deadlines and latency, bus load.

    scripts/vm_run.sh .venv/bin/python scripts/hil_bench.py [--lockstep-s 10] [--realtime-s 60]
    scripts/vm_run.sh .venv/bin/python scripts/hil_bench.py --baseline REV [--pairs 3] [--lockstep-s 10]

Run it natively on a kernel with vcan (the targets, plant_sim/hil/targets.toml: lockstep >= 10x
real time; real time: zero missed 1 kHz deadlines over 60 s, sensor->command p99 <= 200 us), or
through scripts/vm_run.sh (make hil-bench) inside the TCG microVM (target there: 10 s simulated in
<= 15 s wall).
Missed deadlines are counted twice: by the ECU (timerfd expiries > 1 or wake-up > 200 us late)
and on the bus (ECU_ValveCmd spacing > 1.5 ms in the trace). Latency is from trace timestamps:
PLANT_Chassis -> the ECU_ValveCmd whose CMD_SensorCounter names it.
--baseline REV: lockstep speed of this tree against git revision REV side by side in one run:
REV's plant_sim and dbc are extracted into build/hil/bench-base/<rev> (git archive), then the
same drive (same virtual ECU binary) alternates REV, this tree, REV, ... (--pairs times each);
prints every run, the medians and their ratio, and whether the drives are bit-identical: every
array of the plant record (plant.npz) except the wall-clock ones, and per frame ID the sequence
of payloads in the trace (where an ECU_Status falls among the next sample's frames is scheduling).
Writes build/hil/bench.json.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from plant_sim.bus import trace as tr  # noqa: E402
from plant_sim.hil import rig  # noqa: E402
from plant_sim.hil.targets import TARGETS as TG  # noqa: E402


# plant.npz arrays that are wall-clock measurements, not results of the drive
WALL_CLOCK_RECORDS = ("rtt_us", "step_wall_us")
# one lockstep drive in a fresh interpreter on the plant_sim found on PYTHONPATH
# (and the node process's user / system CPU over the drive: its Python vs the kernel's CAN work)
DRIVE = ("import os, sys, json; from plant_sim.hil import rig; t0 = os.times(); r = rig.run(params=sys.argv[1], "
         "road=sys.argv[2], duration=float(sys.argv[3]), vecu=sys.argv[4], name=sys.argv[5], analysis=False, "
         "progress_s=0, latest=False); t1 = os.times(); "
         "print(json.dumps([str(r['out']), t1.user - t0.user, t1.system - t0.system]))")


def baseline_tree(rev: str) -> Path:
    """REV's plant_sim and dbc under build/hil/bench-base/<sha> (extracted once)."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", f"{rev}^{{commit}}"], check=True,
                         capture_output=True, text=True).stdout.strip()
    dest = ROOT / "build" / "hil" / "bench-base" / sha[:12]
    if not (dest / "plant_sim").is_dir():
        dest.mkdir(parents=True, exist_ok=True)
        arc = subprocess.run(["git", "-C", str(ROOT), "archive", sha, "plant_sim", "dbc"], check=True,
                             capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=arc, check=True)
    return dest


def drive(tree: Path, name: str, a) -> dict:
    """One lockstep drive with the plant node of `tree`; its counters and run directory."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, "-c", DRIVE, a.params, a.road, str(a.lockstep_s), a.vecu, name],
                       env=env, cwd=str(tree), capture_output=True, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stderr[-4000:])
        raise RuntimeError(f"hil_bench: the {name} drive failed (exit {r.returncode}; its stderr above)")
    out, user_s, sys_s = json.loads(r.stdout.strip().splitlines()[-1])
    out = Path(out)
    nj = json.loads((out / "node.json").read_text())
    c = nj["counters"]
    return dict(out=str(out), wall_s=c["wall_s"], ms_per_step=c["wall_s"] / c["samples"] * 1e3,
                node_user_sys_ms=(user_s / c["samples"] * 1e3, sys_s / c["samples"] * 1e3),
                phase_ms=dict((k, v / 1e3) for k, v in c["phase_us_per_step"].items()),
                cpu_ms=nj["scenario"].get("cpu_ms_per_step"))


def identical(a: str, b: str) -> dict:
    """Are two drives the same drive? The plant records but the wall-clock arrays, and the frames."""
    ra, rb = np.load(Path(a) / "plant.npz"), np.load(Path(b) / "plant.npz")
    keys = sorted(set(ra.files) - set(WALL_CLOCK_RECORDS))
    differ = [k for k in keys if k not in rb.files or not np.array_equal(ra[k], rb[k])]
    # per ID: where an ECU_Status lands among the plant's next frames depends on the scheduling
    per = []
    for run in (a, b):
        ids: dict[int, list[bytes]] = {}
        for f in tr.read(Path(run) / "trace.log").frames:
            ids.setdefault(f.id, []).append(f.data)
        per.append(ids)
    return dict(records_compared=len(keys), records_differ=differ, frames=sum(map(len, per[0].values())),
                frames_equal=per[0] == per[1])


def node_vs_yardstick(r: dict) -> float:
    """A drive's node CPU per step over its ECU's + candump's (nan without the figures)."""
    c = r["cpu_ms"] or {}
    rest = c.get("ecu", 0.0) + c.get("candump", 0.0)
    return c["node"] / rest if "node" in c and rest > 0 else float("nan")


def compare(a) -> dict:
    base = baseline_tree(a.baseline)
    runs = {"baseline": [], "this": []}
    for i in range(a.pairs):
        for label, tree in (("baseline", base), ("this", ROOT)):
            r = drive(tree, f"bench-{label}-{i}", a)
            runs[label].append(r)
            print(f"hil_bench: {label:8s} run {i}: {a.lockstep_s:g} s simulated in {r['wall_s']:.1f} s wall "
                  f"({r['ms_per_step']:.2f} ms/step); phases ms " +
                  ", ".join(f"{k} {v:.3f}" for k, v in r["phase_ms"].items()) + "; CPU ms/step " +
                  ", ".join(f"{k} {v:.3f}" for k, v in (r["cpu_ms"] or {}).items()) +
                  " (node user {:.3f} + system {:.3f})".format(*r["node_user_sys_ms"]), flush=True)
    med = {k: statistics.median(r["wall_s"] for r in v) for k, v in runs.items()}
    # the node's CPU per step in units of the ECU's and candump's (the same binaries in both trees'
    # drives): the emulator's speed of the moment cancels, which a loaded host moves by 2x
    rel = {k: statistics.median(node_vs_yardstick(r) for r in v) for k, v in runs.items()}
    same = identical(runs["baseline"][0]["out"], runs["this"][0]["out"])
    res = dict(baseline=a.baseline, pairs=a.pairs, median_wall_s=med, speedup=med["baseline"] / med["this"],
               median_node_cpu_vs_ecu_candump=rel, node_speedup=rel["baseline"] / rel["this"],
               identical=same, runs=runs)
    print(f"hil_bench: node CPU per step / (ECU + candump CPU per step), medians: baseline {rel['baseline']:.2f}, "
          f"this tree {rel['this']:.2f}: the node {res['node_speedup']:.2f}x", flush=True)
    print(f"hil_bench: median {a.lockstep_s:g} s drive: baseline {a.baseline} {med['baseline']:.1f} s, this tree "
          f"{med['this']:.1f} s: {res['speedup']:.2f}x; bit-identical: records "
          f"{'yes' if not same['records_differ'] else 'NO ' + ','.join(same['records_differ'])} "
          f"({same['records_compared']} arrays), frames {'yes' if same['frames_equal'] else 'NO'} "
          f"({same['frames']})", flush=True)
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="seed")
    ap.add_argument("--vecu", default=None)
    ap.add_argument("--lockstep-s", type=float, default=10.0)
    ap.add_argument("--realtime-s", type=float, default=None,
                    help="default 60 natively, 3 inside the microVM")
    ap.add_argument("--skip-realtime", action="store_true")
    ap.add_argument("--skip-lockstep", action="store_true")
    ap.add_argument("--baseline", default=None, metavar="REV",
                    help="lockstep speed against git revision REV, side by side (no real-time part)")
    ap.add_argument("--pairs", type=int, default=3, help="--baseline: runs of each, alternating")
    ap.add_argument("--road", default=None, help="--baseline: road (default class C, 20 m/s, seed 1)")
    ap.add_argument("--out", default=str(ROOT / "build" / "hil" / "bench.json"))
    a = ap.parse_args(argv)
    in_vm = bool(os.environ.get("HIL_IN_VM"))
    if a.baseline:
        # absolute: each drive runs in its own tree's directory
        a.vecu = str(Path(a.vecu).resolve()) if a.vecu else str(ROOT / "build" / "hil" / "bin" / a.params / "vecu")
        a.road = a.road or f"iso8608:C:20:{a.lockstep_s:g}:1"
        res = dict(in_vm=in_vm, host=os.uname().release, cpus=os.cpu_count(), compare=compare(a))
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
        print(f"hil_bench: wrote {a.out}")
        return 0
    rt_s = a.realtime_s if a.realtime_s is not None else (3.0 if in_vm else 60.0)
    res = dict(in_vm=in_vm, host=os.uname().release, cpus=os.cpu_count())
    road = f"iso8608:C:20:{max(a.lockstep_s, rt_s):g}:1"

    if not a.skip_lockstep:
        t0 = time.perf_counter()
        r = rig.run(params=a.params, road=road, duration=a.lockstep_s, vecu=a.vecu, name=f"bench-lockstep-{time.strftime('%H%M%S')}",
                    analysis=False, progress_s=2.0, latest=False)
        nj = json.loads((Path(r["out"]) / "node.json").read_text())
        c = nj["counters"]
        s = tr.summary(Path(r["out"]) / "trace.log")
        ph = c.get("phase_us_per_step", {})
        res["lockstep"] = dict(sim_s=c["sim_s"], wall_s=c["wall_s"], speed_vs_real_time=c["speed_vs_real_time"],
                               wall_s_per_sim_s=c["wall_s"] / c["sim_s"] if c["sim_s"] else None,
                               ms_per_step=c["wall_s"] / c["samples"] * 1e3 if c["samples"] else None,
                               # node's per-step phases (plant_sim.hil.node.PHASES), ms; rest = loop overhead
                               phase_ms_per_step=dict({k: round(v / 1e3, 3) for k, v in ph.items()},
                                                      rest=round(c["wall_s"] / max(c["samples"], 1) * 1e3
                                                                 - sum(ph.values()) / 1e3, 3)),
                               cpu_ms_per_step=nj["scenario"].get("cpu_ms_per_step"),
                               fast_io=c.get("fast_io"), nice=dict(rig.LOCKSTEP_NICE) if in_vm else None,
                               frames_in_trace=s.get("frames"), trace_drop_lines=s.get("drop_lines"),
                               rtt_us_p50=c.get("lockstep_rtt_us_p50"), rtt_us_p99=c.get("lockstep_rtt_us_p99"),
                               run_wall_incl_startup_s=time.perf_counter() - t0,
                               target=(f"wall <= {TG.lockstep_vm_wall_per_sim_max:g}x simulated (TCG microVM)" if in_vm
                                       else f">= {TG.lockstep_native_speed_min:g}x real time (native vcan)"),
                               met=(bool(c["wall_s"] <= TG.lockstep_vm_wall_per_sim_max * c["sim_s"]) if in_vm
                                    else bool(c["speed_vs_real_time"] >= TG.lockstep_native_speed_min)),
                               bus_load_pct_sim_time=s.get("bus_load_pct_sim_time"),
                               bus_load_pct_sim_time_with_rig=s.get("bus_load_pct_sim_time_with_rig"))
        print(json.dumps({"lockstep": res["lockstep"]}, indent=2), flush=True)
        L = res["lockstep"]
        print(f"hil_bench: lockstep {L['sim_s']:.1f} s simulated in {L['wall_s']:.1f} s wall "
              f"({L['ms_per_step']:.2f} ms/step, {L['speed_vs_real_time']:.3f}x real time"
              f"{', in the TCG microVM' if in_vm else ''}); per step, ms: "
              + ", ".join(f"{k} {v:.3f}" for k, v in L["phase_ms_per_step"].items())
              + "; CPU per step, ms: " + ", ".join(f"{k} {v:.3f}" for k, v in (L["cpu_ms_per_step"] or {}).items())
              + f"; target {L['target']}: {'met' if L['met'] else 'NOT met'}", flush=True)

    if not a.skip_realtime:
        r = rig.run(params=a.params, road=road, duration=rt_s, vecu=a.vecu, name=f"bench-realtime-{time.strftime('%H%M%S')}",
                    realtime=True, analysis=False, progress_s=5.0, latest=False)
        out = Path(r["out"])
        nj = json.loads((out / "node.json").read_text())
        ecu = json.loads((out / "ecu.json").read_text())
        s = tr.summary(out / "trace.log")
        res["realtime"] = dict(
            duration_s=rt_s, ecu_steps=ecu["steps"], ecu_missed_deadlines=ecu["missed_deadlines"],
            ecu_max_late_us=ecu["max_late_us"], ecu_sync_steps=ecu["sync_steps"],
            ecu_timer_steps=ecu["timer_steps"], plant_overruns=nj["counters"].get("overruns"),
            plant_silent_steps=nj["counters"].get("silent_steps"),
            plant_samples_run=nj["counters"].get("samples"),
            plant_stopped_behind_real_time=nj["counters"].get("stopped_behind_real_time", False),
            bus_missed_deadlines=s.get("cmd_missed_deadlines_on_bus"),
            cmd_period_us_p99=s.get("cmd_period_us_p99"), cmd_period_us_max=s.get("cmd_period_us_max"),
            sensor_to_cmd_us_p50=s.get("sensor_to_cmd_us_p50"), sensor_to_cmd_us_p99=s.get("sensor_to_cmd_us_p99"),
            sensor_to_cmd_us_max=s.get("sensor_to_cmd_us_max"),
            bus_load_pct=s.get("bus_load_pct"),
            bus_load_pct_peak_10ms=s.get("bus_load_pct_peak_10ms"),
            targets="0 missed deadlines over 60 s, sensor->command p99 <= 200 us (native vcan kernel)",
        )
        res["realtime"]["met"] = bool(res["realtime"]["ecu_missed_deadlines"] == 0
                                      and (res["realtime"]["bus_missed_deadlines"] or 0) == 0
                                      and (res["realtime"]["sensor_to_cmd_us_p99"] or 1e9) <= 200)
        print(json.dumps({"realtime": res["realtime"]}, indent=2), flush=True)
        R = res["realtime"]
        print(f"hil_bench: real time {rt_s:g} s: ECU missed deadlines {R['ecu_missed_deadlines']}, on the bus "
              f"{R['bus_missed_deadlines']}, sensor->command p99 {R['sensor_to_cmd_us_p99']} us; target "
              f"{R['targets']}: {'met' if R['met'] else 'NOT met'}", flush=True)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"hil_bench: wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
