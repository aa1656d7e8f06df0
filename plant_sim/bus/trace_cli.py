"""Inspect a HIL trace: decoded table, per-ID counts, bus load, latency; export it.

    plant-sim trace build/hil/latest/trace.log [--rows 60] [--ids 080,300] [--json] [--export DIR]

Any format python-can's LogReader opens: candump -L .log (with or without the R/T direction
suffix), Vector .asc / .blf. Nothing is dropped: lines that are not frames, error frames (candump
-e) and CAN FD frames are counted and reported; a trace with no frame is an error (exit 2). --export DIR writes trace.asc, trace.blf and, for a lockstep trace,
trace_sim.log (candump -L on the simulated 1 kHz clock) into DIR.

Decoding uses the project codec (plant_sim.bus.codec: cantools + the DBC, E2E CRC checked; a bad frame
is shown with '!!'). Bus load is worst-case-stuffing arithmetic (as `canbusload -e`) at
1 Mbit/s; RIG_Tick is rig plumbing and is excluded from the production figure.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from plant_sim import console
from plant_sim.bus import trace


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim trace", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trace", nargs="?", default="build/hil/latest/trace.log")
    ap.add_argument("--rows", type=int, default=40, help="decoded rows to print (0 = all)")
    ap.add_argument("--ids", default="", help="only these IDs in the table, hex, comma separated")
    ap.add_argument("--bitrate", type=float, default=trace.BITRATE, help="bit/s (default: the DBC bus, 1 Mbit/s)")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON only")
    ap.add_argument("--export", metavar="DIR", help="write trace.asc, trace.blf, trace_sim.log here")
    a = ap.parse_args(argv)
    try:
        tr = trace.read(a.trace)
    except trace.TraceError as e:
        print(f"plant-sim trace: error: {e}", file=sys.stderr)
        return 2
    summ = trace.summary(a.trace, tr)
    if a.export:
        try:
            Path(a.export).mkdir(parents=True, exist_ok=True)
            written = trace.export(tr, a.export, a.bitrate)
        except OSError as e:
            print(f"plant-sim trace: error: cannot write into {a.export!r}: {e.strerror or e}",
                  file=sys.stderr)
            return 2
        print(f"plant-sim trace: wrote {', '.join(str(p) for p in written.values())}", file=sys.stderr)
    if a.bitrate != trace.BITRATE:
        summ.update(trace.bus_load(tr, a.bitrate))
    if a.json:
        print(json.dumps(summ, indent=2))
        return 0
    ids = {int(x, 16) for x in a.ids.split(",") if x} or None
    print(trace.format_table(tr, limit=a.rows or None, ids=ids))
    print()
    span = summ.get("span_s", 0.0)
    print(f"{a.trace}: {len(tr.frames)} frames over {span:.3f} s"
          + (f", {len(tr.drop_lines)} DROPCOUNT line(s): the trace is INCOMPLETE" if tr.drop_lines else
             ", no drops reported by candump")
          + (f"; {len(tr.other_lines)} line(s) that are not frames" if tr.other_lines else "")
          + (f"; {tr.error_frames} error frame(s)" if tr.error_frames else "")
          + (f"; {tr.fd_frames} CAN FD frame(s) (the DBC's bus is classic CAN)" if tr.fd_frames else ""))
    print(f"{'ID':>6}  {'message':<15} {'frames':>8} {'rate/s':>9} {'load %':>7}")
    for cid, d in trace.bus_load(tr, a.bitrate).get("per_id", {}).items():
        rate = d["frames"] / span if span else 0.0
        print(f"{cid:>6}  {d['name']:<15} {d['frames']:>8} {rate:>9.1f} {d['load_pct']:>7.2f}")
    print(f"bus load at {a.bitrate / 1e6:g} Mbit/s, worst-case stuffing: {summ.get('bus_load_pct', 0):.2f} % "
          f"(production frames), {summ.get('bus_load_pct_with_rig', 0):.2f} % with RIG_Tick; "
          f"peak 10 ms window {summ.get('bus_load_pct_peak_10ms', 0):.2f} %; "
          f"DBC nominal {summ.get('bus_load_pct_nominal', 0):.2f} %")
    if "bus_load_pct_sim_time" in summ:
        print(f"lockstep trace ({summ['sim_span_s']:.3f} s simulated): per simulated time "
              f"{summ['bus_load_pct_sim_time']:.2f} % production, "
              f"{summ['bus_load_pct_sim_time_with_rig']:.2f} % with RIG_Tick (the load on a real 1 kHz bus)")
    if "sensor_to_cmd_us_p50" in summ:
        print(f"sensor->command latency: p50 {summ['sensor_to_cmd_us_p50']:.0f} us, p99 "
              f"{summ['sensor_to_cmd_us_p99']:.0f} us, max {summ['sensor_to_cmd_us_max']:.0f} us "
              f"({summ['sensor_to_cmd_n']} commands)")
    if "cmd_period_us_mean" in summ:
        print(f"ECU_ValveCmd spacing: mean {summ['cmd_period_us_mean']:.0f} us, p99 "
              f"{summ['cmd_period_us_p99']:.0f} us, max {summ['cmd_period_us_max']:.0f} us, "
              f"gaps > 1.5 ms: {summ['cmd_missed_deadlines_on_bus']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
