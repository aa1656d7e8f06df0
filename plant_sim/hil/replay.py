"""Real-time check of the virtual ECU without a 1 kHz Python plant: a recorded lockstep run's plant
frames replayed at 1 kHz by a C frame source (firmware/port/linux/tools/frame_source.c: a timerfd
on CLOCK_MONOTONIC) into `vecu --realtime`, and what the ECU answers measured.

    python -m plant_sim.hil.replay --recording build/hil/latest/trace.log [--duration 60]
        [--speed F] [--gap AT_MS:LEN_MS] [--stop-at MS] [--rt-prio N] [--out DIR]

(through scripts/vm_run.sh where the kernel has no vcan; `make hil-rt`). Measured, per run:
missed deadlines counted by the ECU (`vecu --stats`: timerfd expiries > 1 or a wake-up > 200 us
late) and on the bus (ECU_ValveCmd spacing > 1.5 ms), sensor -> command latency p50/p99/max and
command-period jitter from the source's log (candump -L: sent frames stamped before their write,
received ones by the kernel), the source's own lateness, and the ECU's commands against the
recording's, sample by sample: the recorded run is deterministic, so a real-time ECU that steps
once per sample on the same frames must send the same CMD_Voltage, CMD_ForceRef and
CMD_StrutActive; a step of its timer in between (data late) or a different INIT -> ACTIVE step
ends the match. The perturbations (--speed, --gap, --stop-at) show the supervisor's timing:
timeouts, STEP_LATE and the safe state, timed as the lockstep fault campaign (plant_sim.hil.rig
BOUND_*).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from plant_sim import console
from plant_sim.bus import trace as trace_mod
from plant_sim.bus.codec import Codec
from plant_sim.bus.flags import FLAG, word as fault_word
from plant_sim.bus.trace import ID_ACT, ID_CHS, ID_CMD, ID_STATUS, ID_TICK
from plant_sim.dbcfile import value_table
from plant_sim.hil.rig import HIL_OUT, Proc, RigError, _cpu_ns, ensure_iface, log

SOURCE = HIL_OUT / "bin" / "frame_source"
PERIOD_US = trace_mod.TICK_PERIOD_S * 1e6       # the DBC's 1 ms period
LEAD_S = 1.0     # from the source's "ready" to its first frame: the ECU starts in between
# after the last frame the source listens this long: a stopped stream's FAILSAFE comes after the
# RX timeout, the 50 ms ramp and the next ECU_Status (~65 ms; in the microVM up to ~15 ms later)
TAIL_S = 0.3
# the signals of ECU_ValveCmd that the law computes (its counter and CRC depend on the step count)
CMD_LAW_SIGNALS = ("CMD_Voltage", "CMD_ForceRef", "CMD_StrutActive", "CMD_SensorCounter")
TIMEOUT_FLAGS = ("CHS_TIMEOUT", "ACT_TIMEOUT")
STATES = value_table("ECU_Status", "ST_State")
ACTIVE = next(k for k, v in STATES.items() if v == "ACTIVE")
FAILSAFE = next(k for k, v in STATES.items() if v == "FAILSAFE")


class ReplayError(RuntimeError):
    """The frame source or the virtual ECU could not run, or the recording has nothing to replay."""


@dataclass(frozen=True)
class Perturbation:
    """How the source departs from the recording's 1 kHz (ms of the recording's time), and an ECU
    that is not scheduled for a while (SIGSTOP .. SIGCONT; at_ms from the first frame, wall clock)."""
    speed: float = 1.0
    gaps: tuple[tuple[float, float], ...] = ()      # (at_ms, len_ms)
    stop_at_ms: float | None = None
    ecu_pause: tuple[float, float] | None = None    # (at_ms, len_ms)

    def argv(self) -> list[str]:
        a = ["--speed", f"{self.speed:g}"]
        for at, ln in self.gaps:
            a += ["--gap", f"{at:g}:{ln:g}"]
        if self.stop_at_ms is not None:
            a += ["--stop-at", f"{self.stop_at_ms:g}"]
        return a


def _pause(pid: int, at: float, length: float) -> None:
    """Stop process `pid` at time.monotonic() `at` for `length` s (an ECU that is not scheduled)."""
    time.sleep(max(at - time.monotonic(), 0.0))
    os.kill(pid, signal.SIGSTOP)
    time.sleep(length)
    os.kill(pid, signal.SIGCONT)


def _tail(path: Path) -> str:
    return path.read_text(errors="replace").strip()[-300:] if path.exists() else "(no log)"


def _hex(*ids: int) -> str:
    return ",".join(f"{i:03X}" for i in ids)


def replay(recording: str | os.PathLike[str], vecu: str | os.PathLike[str],
           out: str | os.PathLike[str], iface: str = "vcan0", duration: float | None = None,
           perturbation: Perturbation = Perturbation(), rt_prio: int = 0, mode: str = "tdc",
           source: str | os.PathLike[str] = SOURCE) -> dict:
    """One real-time replay of `recording` (a lockstep trace.log) into `vecu --realtime`; the
    run's files go to `out` (replay.log, source.json, ecu.json, ecu.log). Returns analyse()."""
    recording, vecu, source, out = Path(recording), Path(vecu), Path(source), Path(out)
    for p, what, hint in ((recording, "recording", "a lockstep run's trace.log: make hil"),
                          (vecu, "virtual ECU", "make hil-vecu"), (source, "frame source", "make hil-rt builds it")):
        if not p.exists():
            raise ReplayError(f"{what} {p} does not exist ({hint})")
    ensure_iface(iface)
    out.mkdir(parents=True, exist_ok=True)
    for f in ("replay.log", "source.json", "ecu.json", "ecu.log", "source.log", "cpu.json"):
        (out / f).unlink(missing_ok=True)
    # rt_prio: SCHED_FIFO for source and ECU alike: at equal priority the source sends both frames
    # of a sample, then the ECU runs once with both queued (one wake-up a sample; with the ECU
    # above the source, two: measured worse in the microVM, where every switch is expensive)
    prio = ecu_prio = ["--rt-prio", str(rt_prio)] if rt_prio else []
    # in the microVM build/ is a 9p mount: the ECU's log (a line per state change) goes to the
    # guest's tmpfs during the run, so a write never stalls a step (as the rig's candump trace)
    in_vm = bool(os.environ.get("HIL_IN_VM"))
    ecu_log = Path(tempfile.mkstemp(prefix="replay-ecu-", suffix=".log")[1]) if in_vm else out / "ecu.log"
    argv: list[str | os.PathLike[str]] = [
            source, "-i", iface, "-f", recording, "-I", _hex(ID_CHS, ID_ACT), "-t", _hex(ID_TICK),
            "-R", _hex(ID_CMD, ID_STATUS), "--period-us", f"{PERIOD_US:g}", "-o", out / "replay.log",
            "--stats", out / "source.json", "--lead-ms", f"{LEAD_S * 1e3:g}", "--tail-ms", f"{TAIL_S * 1e3:g}",
            *perturbation.argv(), *prio]
    if duration is not None:
        argv += ["--duration", f"{duration:g}"]
    log(f"replay: {' '.join(str(a) for a in argv)}")
    # the source loads the recording first, then says it is ready and starts LEAD_S later: the ECU
    # is started in between, so its counters cover the replay and not the loading
    src = Proc(argv, out / "source.log")
    ecu = None
    try:
        if not src.wait_log("frame_source: ready", 60.0):
            raise ReplayError(f"frame source did not start: {_tail(out / 'source.log')}")
        t_first = time.monotonic() + LEAD_S       # the source's first frame, within the log poll
        ecu = Proc([vecu, "-i", iface, "--realtime", "--mode", mode, "--stats", out / "ecu.json", *ecu_prio],
                   ecu_log)
        if not ecu.wait_log("vecu: running", LEAD_S):
            raise ReplayError(f"virtual ECU not running {LEAD_S:g} s after the source was ready; see {ecu_log}")
        if perturbation.ecu_pause is not None:
            _pause(ecu.p.pid, t_first + perturbation.ecu_pause[0] / 1e3, perturbation.ecu_pause[1] / 1e3)
        rc = src.p.wait()
        src.close()
        ecu_cpu = _cpu_ns(ecu.p.pid)
        (out / "cpu.json").write_text(json.dumps({"ecu_s": None if ecu_cpu is None else ecu_cpu / 1e9}) + "\n")
        if rc != 0:
            raise ReplayError(f"frame source exited {rc}: {_tail(out / 'source.log')}")
    finally:
        src.kill()
        if ecu is not None:
            ecu.stop()
        if ecu_log != out / "ecu.log" and ecu_log.exists():
            shutil.move(ecu_log, out / "ecu.log")
    return analyse(recording, out, perturbation)


def recorded_commands(tr: trace_mod.Trace, codec: Codec) -> list[dict]:
    """The law's signals of the ECU_ValveCmd answering each RIG_Tick of a lockstep trace."""
    out: list[dict] = []
    waiting = False
    for f in tr.frames:
        if f.id == ID_TICK:
            if waiting:
                out.append({})        # a tick without an answer: nothing to compare there
            waiting = True
        elif f.id == ID_CMD and waiting:
            d = codec.decode_frame(f.id, f.data)
            out.append({s: d[s] for s in CMD_LAW_SIGNALS})
            waiting = False
    return out


def replayed_commands(tr: trace_mod.Trace, codec: Codec) -> tuple[list[list[dict]], list[float]]:
    """Per replayed sample (a PLANT_Chassis starts one): the ECU_ValveCmds that name it (the
    newest sample sent with the alive counter their CMD_SensorCounter carries, as
    plant_sim.bus.trace.latency matches them), and the sample's send time. Commands before the
    first sample are the ECU's INIT steps without data: not counted."""
    per: list[list[dict]] = []
    t_sample: list[float] = []
    newest: dict[int, int] = {}         # alive counter -> the newest sample sent with it
    for f in tr.frames:
        if f.id == ID_CHS and len(f.data) >= 2:
            newest[f.data[1] & 0x0F] = len(per)
            per.append([])
            t_sample.append(f.t)
        elif f.id == ID_CMD:
            d = codec.decode_frame(f.id, f.data)
            k = newest.get(int(d["CMD_SensorCounter"]))
            if k is not None:
                per[k].append({s: d[s] for s in CMD_LAW_SIGNALS})
    return per, t_sample


def compare_commands(rec: list[dict], rep: list[list[dict]]) -> dict:
    """Sample k's replayed command = the recording's? The timing allows the comparison up to the
    first departure from lockstep's step pattern: a sample no step answered (the ECU was too late
    for it), an active sample (the strut closed, the law running) answered by more than one step
    (the ECU's timer stepped in between: its memory moved on), or a supervisor state reached at a
    different sample (CMD_StrutActive differs: qualification and timeouts are timed). Before it
    every command must be equal; after it the loop's memory differs for good, so from there on the
    share of equal commands is reported, not asserted."""
    n = min(len(rec), len(rep))

    def departs(k: int) -> bool:
        strut = rec[k].get("CMD_StrutActive")
        return (not rep[k] or not rec[k] or any(c["CMD_StrutActive"] != strut for c in rep[k])
                or (strut == 1 and len(rep[k]) != 1))

    departure = next((k for k in range(n) if departs(k)), n)
    before = [k for k in range(departure) if any(c != rec[k] for c in rep[k])]
    equal = sum(1 for k in range(n) if len(rep[k]) == 1 and rep[k][0] == rec[k])
    return dict(samples=n, timing_departure=departure, differ_before_departure=len(before),
                first_difference_before_departure=before[0] if before else None,
                equal=equal, equal_share=equal / n if n else None,
                extra_steps=sum(max(len(c) - 1, 0) for c in rep[:n]),
                no_command=sum(1 for c in rep[:n] if not c))


def _timeline(tr: trace_mod.Trace, codec: Codec
              ) -> tuple[list[tuple[float, dict[str, Any], int]], list[tuple[float, dict[str, Any]]]]:
    """(t, ECU_Status signals, fault word) and (t, ECU_ValveCmd signals) in trace order."""
    st: list[tuple[float, dict[str, Any], int]] = []
    cmd: list[tuple[float, dict[str, Any]]] = []
    for f in tr.frames:
        if f.id == ID_STATUS:
            d = codec.decode_frame(f.id, f.data)
            st.append((f.t, d, fault_word(d)))
        elif f.id == ID_CMD:
            cmd.append((f.t, codec.decode_frame(f.id, f.data)))
    return st, cmd


def _ms(t: float | None, t0: float) -> float | None:
    return None if t is None else round((t - t0) * 1e3, 3)


def supervisor_timing(tr: trace_mod.Trace, codec: Codec, t_fault: float, t_clear: float | None) -> dict:
    """The lockstep campaign's figures for an interruption of the sensor stream from t_fault (the
    first sample that did not come) to t_clear (the first that came again): timeout flag visible
    in an ECU_Status, strut passive and 0 V in an ECU_ValveCmd, FAILSAFE, and ACTIVE again."""
    st, cmd = _timeline(tr, codec)
    tmask = sum(FLAG[n] for n in TIMEOUT_FLAGS)
    end = t_clear if t_clear is not None else float("inf")
    detect = next((t for t, _, w in st if t_fault <= t and w & tmask), None)
    passive = next((t for t, d in cmd if t_fault <= t < end and int(d["CMD_StrutActive"]) == 0), None)
    zero_v = next((t for t, d in cmd if t_fault <= t < end and float(d["CMD_Voltage"]) == 0.0), None)
    failsafe = next((t for t, d, _ in st if t_fault <= t < end and int(d["ST_State"]) == FAILSAFE), None)
    recover = None if t_clear is None else next(
        (t for t, d, _ in st if t >= t_clear and int(d["ST_State"]) == ACTIVE), None)
    # the longest command spacing from the last sample before the interruption to the first after
    # it (the ECU's timer keeps stepping while data is missing)
    period_s = PERIOD_US * 1e-6
    during = np.array([t for t, _ in cmd if t_fault - period_s <= t < end + period_s])

    def steps(t_event: float | None) -> int | None:
        """The ECU's steps (a command each) after its answer to the last sample, up to t_event: the
        supervisor's contract counts steps, which a stalled host stretches in time but not in number."""
        return None if t_event is None else sum(1 for t, _ in cmd if t_fault - period_s < t <= t_event) - 1

    last_before = next((d for t, d in reversed(cmd) if t < t_fault), None)
    return dict(detect_ms=_ms(detect, t_fault), passive_ms=_ms(passive, t_fault),
                zero_v_ms=_ms(zero_v, t_fault), failsafe_ms=_ms(failsafe, t_fault),
                passive_steps=steps(passive), zero_v_steps=steps(zero_v),
                # the strut active at the interruption: else its passive and 0 V come for free
                strut_active_before=last_before is not None and int(last_before["CMD_StrutActive"]) == 1,
                recover_ms=_ms(recover, t_clear) if t_clear is not None else None,
                cmd_period_us_max_during=float(np.diff(during).max() * 1e6) if during.size > 1 else None,
                step_late_flags=sum(1 for _, _, w in st if w & FLAG["STEP_LATE"]))


def analyse(recording: Path, out: Path, perturbation: Perturbation = Perturbation()) -> dict:
    """The figures of a replay directory (replay.log, source.json, ecu.json); writes replay.json."""
    codec = Codec()
    rtr = trace_mod.read(out / "replay.log")
    # latency and spacing only: the bus-load histogram is not needed here (and its numpy sort
    # crashed once under TCG)
    summ = trace_mod.latency(rtr) | trace_mod.cmd_period_stats(rtr)
    ecu = json.loads((out / "ecu.json").read_text())
    src = json.loads((out / "source.json").read_text())
    rec_cmds = recorded_commands(trace_mod.read(recording), codec)
    rep_cmds, t_sample = replayed_commands(rtr, codec)
    res = dict(recording=str(recording), perturbation=perturbation.__dict__ | {"gaps": list(perturbation.gaps)},
               in_vm=bool(os.environ.get("HIL_IN_VM")), samples=len(t_sample), source=src,
               ecu={k: ecu[k] for k in ("steps", "sync_steps", "timer_steps", "missed_deadlines", "max_late_us",
                                        "rxq_ovfl_drops", "tx_errors", "final_state", "rx_accepted")},
               bus={k: summ.get(k) for k in ("sensor_to_cmd_us_p50", "sensor_to_cmd_us_p99", "sensor_to_cmd_us_max",
                                              "sensor_to_cmd_n", "cmd_period_us_mean", "cmd_period_us_p99",
                                              "cmd_period_us_max", "cmd_missed_deadlines_on_bus", "cmd_frames")},
               commands=compare_commands(rec_cmds, rep_cmds))
    ts = np.array([f.t for f in rtr.frames if f.id == ID_CMD])
    if ts.size > 2:
        d = np.diff(ts) * 1e6
        res["bus"]["cmd_period_jitter_us_std"] = float(d.std())
        res["bus"]["cmd_period_us_p1"] = float(np.percentile(d, 1))
    if t_sample and (perturbation.gaps or perturbation.stop_at_ms is not None):
        period_s = PERIOD_US * 1e-6 / perturbation.speed
        # the interruption: the end of a stopped stream, or the first gap
        # (sample k of a lockstep recording is at k periods of its time)
        if perturbation.stop_at_ms is not None:
            t_fault, t_clear = t_sample[-1] + period_s, None
        else:
            k = int(round(perturbation.gaps[0][0] * 1e3 / PERIOD_US))
            t_fault, t_clear = t_sample[k - 1] + period_s, t_sample[k]
        res["interruption"] = dict(t_fault=t_fault, t_clear=t_clear,
                                   length_ms=None if t_clear is None else (t_clear - t_fault) * 1e3,
                                   **supervisor_timing(rtr, codec, t_fault, t_clear))
    st, cmd = _timeline(rtr, codec)
    if perturbation.ecu_pause is not None and len(cmd) > 1:
        tc = np.array([t for t, _ in cmd])
        i = int(np.argmax(np.diff(tc)))
        after = next(((t, w) for t, _, w in st if t > tc[i + 1]), None)
        res["ecu_pause"] = dict(silent_ms=float((tc[i + 1] - tc[i]) * 1e3),
                                status_after_ms=None if after is None else float((after[0] - tc[i + 1]) * 1e3),
                                step_late_after=bool(after and after[1] & FLAG["STEP_LATE"]),
                                timeout_after=bool(after and after[1] & sum(FLAG[n] for n in TIMEOUT_FLAGS)))
    res["status"] = dict(frames=len(st), step_late=sum(1 for _, _, w in st if w & FLAG["STEP_LATE"]),
                         states=sorted({STATES.get(int(d["ST_State"]), "?") for _, d, _ in st}),
                         early_flag="STEP_EARLY" in FLAG,
                         step_early=sum(1 for _, _, w in st if "STEP_EARLY" in FLAG and w & FLAG["STEP_EARLY"]))
    # CPU of each over the replay's wall time (the ECU's from its start, LEAD_S before the first frame)
    wall = src.get("wall_s") or 0.0
    ecu_cpu = json.loads((out / "cpu.json").read_text()).get("ecu_s") if (out / "cpu.json").exists() else None
    res["cpu_share_of_wall"] = {"source": src.get("cpu_s", 0.0) / wall if wall else None,
                                "ecu": ecu_cpu / (wall + src.get("lead_s", 0.0)) if ecu_cpu and wall else None}
    (out / "replay.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    return res


def format_summary(r: dict) -> str:
    b, e, c, s = r["bus"], r["ecu"], r["commands"], r["source"]
    def us(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.0f} us"
    line = (f"replay {r['samples']} samples{' (microVM)' if r['in_vm'] else ''}: ECU missed deadlines "
            f"{e['missed_deadlines']} (max late {e['max_late_us']} us), on the bus {b['cmd_missed_deadlines_on_bus']}; "
            f"sensor->command p50 {us(b['sensor_to_cmd_us_p50'])}, p99 {us(b['sensor_to_cmd_us_p99'])}, max "
            f"{us(b['sensor_to_cmd_us_max'])}; command period p1 {us(b.get('cmd_period_us_p1'))} p99 "
            f"{us(b['cmd_period_us_p99'])} max {us(b['cmd_period_us_max'])} (std {us(b.get('cmd_period_jitter_us_std'))}); "
            f"ECU steps {e['steps']} ({e['sync_steps']} on data, {e['timer_steps']} on its timer); source late "
            f"p99 {s['late_us_p99']} us max {s['late_us_max']} us; commands = recording: {c['equal']}/{c['samples']}; "
            f"lockstep's step pattern kept for {c['timing_departure']} samples, "
            f"{c['differ_before_departure']} commands differ there")
    if r.get("cpu_share_of_wall"):
        line += "; CPU share of wall: " + ", ".join(f"{k} {v:.0%}" for k, v in r["cpu_share_of_wall"].items()
                                                    if v is not None)
    if "interruption" in r:
        i = r["interruption"]
        line += (f"; interruption {i['length_ms'] if i['length_ms'] is None else round(i['length_ms'], 1)} ms: "
                 f"detect {i['detect_ms']}, passive {i['passive_ms']}, 0 V {i['zero_v_ms']}, FAILSAFE "
                 f"{i['failsafe_ms']}, ACTIVE again {i['recover_ms']} ms")
    return line


def _gap(text: str) -> tuple[float, float]:
    try:
        at, ln = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--gap {text!r}: expected AT_MS:LEN_MS, e.g. 500:10") from None
    return at, ln


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim replay", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--recording", default=str(HIL_OUT / "latest" / "trace.log"),
                    help="a lockstep run's trace.log (candump -L; default build/hil/latest)")
    ap.add_argument("--vecu", default=str(HIL_OUT / "bin" / "seed" / "vecu"))
    ap.add_argument("--source", default=str(SOURCE))
    ap.add_argument("--channel", "--iface", default="vcan0")
    ap.add_argument("--duration", type=float, default=None, help="s of the recording to replay (default all)")
    ap.add_argument("--speed", type=float, default=1.0, help="> 1: faster than the recording")
    ap.add_argument("--gap", type=_gap, action="append", default=[], help="AT_MS:LEN_MS, the source holds")
    ap.add_argument("--stop-at", type=float, default=None, help="ms: the source stops sending")
    ap.add_argument("--rt-prio", type=int, default=0, help="SCHED_FIFO priority of ECU and source (0: none)")
    ap.add_argument("--mode", default="tdc", choices=("tdc", "open_loop"))
    ap.add_argument("--out", default=str(HIL_OUT / "replay"))
    a = ap.parse_args(argv)
    try:
        r = replay(a.recording, a.vecu, a.out, iface=a.channel, duration=a.duration, rt_prio=a.rt_prio,
                   perturbation=Perturbation(a.speed, tuple(a.gap), a.stop_at), mode=a.mode, source=a.source)
    except (ReplayError, RigError, trace_mod.TraceError, OSError) as e:
        return console.fail("plant-sim replay", e)
    print(format_summary(r))
    print(f"plant-sim replay: wrote {Path(a.out) / 'replay.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
