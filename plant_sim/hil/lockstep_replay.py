"""Lockstep replay of a recorded HIL run into a fresh virtual ECU: the determinism check.

    plant-sim replay build/hil/latest/trace.log [--vecu build/hil/bin/seed/vecu] [--channel vcan0]
    make hil-replay TRACE=build/hil/latest/trace.log

Every frame the recording has from the plant and the rig (and from anyone else on the bus) is
sent again in its order, one simulated period at a time, and each period waits for the ECU's
answers (paced by the ECU, not by the trace's time stamps, so a slow machine replays as exactly
as a fast one). Each frame the ECU sends back is compared bit for bit with the one it sent in the
recording. A period whose answers do not come within --timeout is a drop. Senders come from the
DBC (BO_ ... <sender>): frames of ECU-sent messages are the answers, all others the inputs.

The virtual ECU is started fresh (the recording's came up fresh too); the parameter set and
loop mode are taken from the run directory's node.json. A recording with rig faults that
cannot be replayed (the ECU killed and restarted, a cangen babbler) is refused with the reason.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from plant_sim import console
from plant_sim.bus import trace as trace_mod
from plant_sim.dbcfile import load_dbc
from plant_sim.hil.rig import HIL_OUT, Proc, RigError, default_vecu, ensure_iface

TICK_MESSAGE = "RIG_Tick"
COMMAND_MESSAGE = "ECU_ValveCmd"
ECU_NODE = "ECU"
UNREPLAYABLE_FAULTS = {"kill_ecu": "the ECU was killed and restarted during the drive",
                       "babble": "a cangen babbler's frames raced the ECU's receive queue",
                       "tick_flood": "a cangen flood of RIG_Tick raced the ECU's receive queue",
                       "cmd_flood": "a cangen flood of ECU_ValveCmd is in the ECU's answers"}
DEFAULT_TIMEOUT_S = 2.0       # per period: the VM's lockstep answers in ~3 ms; a drop is far beyond
ECU_START_S = 20.0


class ReplayError(ValueError):
    """A recording that cannot be replayed, or a virtual ECU that does not start (named)."""


@dataclass
class Period:
    inputs: list = field(default_factory=list)    # trace frames sent to the ECU, ending with RIG_Tick
    answers: list = field(default_factory=list)   # the ECU's frames of the recording after the tick


def periods(tr: trace_mod.Trace) -> list[Period]:
    """The recording cut into lockstep periods: the input frames up to and including a RIG_Tick,
    then the ECU frames until the next tick. Frames after the last tick are not a period."""
    db = load_dbc()
    ecu_ids = {m.frame_id for m in db.messages if ECU_NODE in m.senders}
    tick_id = db.get_message_by_name(TICK_MESSAGE).frame_id
    out: list[Period] = []
    cur = Period()
    for f in tr.frames:
        if f.id in ecu_ids:
            if out:
                out[-1].answers.append(f)
            continue            # an ECU frame before the first tick: nothing sent it yet
        cur.inputs.append(f)
        if f.id == tick_id:
            out.append(cur)
            cur = Period()
    return out


@dataclass
class Result:
    periods: int = 0
    compared: dict = field(default_factory=dict)     # message name -> frames compared
    identical: dict = field(default_factory=dict)    # message name -> bit-identical frames
    drops: int = 0                                   # periods whose answers did not all come
    extra: int = 0                                   # ECU frames beyond the recording's
    first_mismatch: dict | None = None

    @property
    def met(self) -> bool:
        return (self.drops == 0 and self.extra == 0 and self.periods > 0
                and all(self.identical.get(k, 0) == n for k, n in self.compared.items()))

    def to_dict(self) -> dict:
        return dict(periods=self.periods, compared=self.compared, identical=self.identical,
                    drops=self.drops, extra=self.extra, first_mismatch=self.first_mismatch, met=self.met)


def _scenario(trace_path: Path) -> dict:
    node = trace_path.parent / "node.json"
    if not node.exists():
        return {}
    return json.loads(node.read_text()).get("scenario", {})


def check_replayable(scenario: dict) -> None:
    for f in scenario.get("faults", []):
        why = UNREPLAYABLE_FAULTS.get(f.get("kind"))
        if why:
            raise ReplayError(f"the recording has a {f['kind']} fault ({why}): not replayable in "
                              f"lockstep; replay a drive without it")


def _msg(f: trace_mod.Frame, channel: str) -> can.Message:
    return can.Message(arbitration_id=f.id, is_extended_id=f.ext, is_remote_frame=f.rtr,
                       dlc=0 if f.rtr else len(f.data), data=None if f.rtr else f.data, channel=channel)


def replay(pers: list[Period], bus: can.BusABC, timeout_s: float = DEFAULT_TIMEOUT_S,
           progress: Any = None) -> Result:
    """Send each period's inputs, collect as many ECU frames as the recording has for it (a
    command at least), compare them bit for bit."""
    db = load_dbc()
    names = {m.frame_id: m.name for m in db.messages}
    ecu_ids = {m.frame_id for m in db.messages if ECU_NODE in m.senders}
    res = Result()
    for k, per in enumerate(pers):
        for f in per.inputs:
            bus.send(_msg(f, bus.channel_info))
        got: list[can.Message] = []
        t_end = time.monotonic() + timeout_s
        while len(got) < len(per.answers):
            m = bus.recv(max(0.0, t_end - time.monotonic()))
            if m is None:
                break
            if m.arbitration_id in ecu_ids and not m.is_error_frame:
                got.append(m)
        if len(got) < len(per.answers):
            res.drops += 1
        for want, m in zip(per.answers, got):
            name = names.get(want.id, f"0x{want.id:X}")
            res.compared[name] = res.compared.get(name, 0) + 1
            same = m.arbitration_id == want.id and bytes(m.data) == want.data
            res.identical[name] = res.identical.get(name, 0) + (1 if same else 0)
            if not same and res.first_mismatch is None:
                res.first_mismatch = dict(period=k, message=name, recorded=want.data.hex().upper(),
                                          replayed=f"{m.arbitration_id:03X}#{bytes(m.data).hex().upper()}")
        res.periods += 1
        if progress is not None:
            progress.update(1)
    # anything the ECU sent beyond the recording's answers (after the last period)
    while True:
        m = bus.recv(0.05)
        if m is None:
            break
        if m.arbitration_id in ecu_ids:
            res.extra += 1
    return res


def run(trace_path: Path, vecu: Path | None, channel: str, out: Path, timeout_s: float) -> Result:
    tr = trace_mod.read(trace_path)
    scen = _scenario(trace_path)
    check_replayable(scen)
    if scen.get("realtime"):
        raise ReplayError(f"{trace_path}: a real-time recording (no RIG_Tick pacing): replay a lockstep run")
    pers = periods(tr)
    if not pers:
        raise ReplayError(f"{trace_path}: no {TICK_MESSAGE} in the trace: not a lockstep recording")
    vecu = vecu or (Path(scen["vecu"]) if scen.get("vecu") else default_vecu(scen.get("params", "seed")))
    if not vecu.exists():
        raise ReplayError(f"virtual ECU {vecu} not built (make hil-vecu PARAMS={scen.get('params', 'seed')})")
    ensure_iface(channel)
    out.mkdir(parents=True, exist_ok=True)
    # the recording's key of the aggregated MAC: the fresh ECU answers PLANT_Auth as the recorded one
    auth = ["--auth-key", scen["auth_key"]] if scen.get("auth_key") else []
    ecu = Proc([vecu, "-i", channel, "--lockstep", "--mode", scen.get("mode", "tdc"), *auth], out / "ecu.log")
    try:
        if not ecu.wait_log("vecu: running", ECU_START_S):
            raise ReplayError(f"virtual ECU did not start; see {out / 'ecu.log'}")
        db = load_dbc()
        ecu_filters = [{"can_id": m.frame_id, "can_mask": 0x7FF, "extended": False}
                       for m in db.messages if ECU_NODE in m.senders]
        with can.Bus(interface="socketcan", channel=channel, receive_own_messages=False,
                     can_filters=ecu_filters) as bus:
            prog = console.progress(len(pers), "replay")
            try:
                res = replay(pers, bus, timeout_s, prog)
            finally:
                prog.close()
    finally:
        ecu.stop()
    (out / "replay.json").write_text(json.dumps(dict(trace=str(trace_path), vecu=str(vecu), **res.to_dict()),
                                                indent=2) + "\n")
    return res


def format_result(res: Result) -> str:
    lines = [f"replay: {res.periods} periods, {res.drops} dropped, {res.extra} extra ECU frames"]
    for name, n in sorted(res.compared.items()):
        same = res.identical.get(name, 0)
        lines.append(f"  {name:<14s} {same}/{n} bit-identical ({100.0 * same / n:.2f} %)")
    if res.first_mismatch:
        fm = res.first_mismatch
        lines.append(f"  first difference: period {fm['period']}, {fm['message']}: recorded "
                     f"{fm['recorded']}, replayed {fm['replayed']}")
    lines.append(f"replay: 100 % bit-identical, 0 drops: {'met' if res.met else 'NOT met'}")
    return "\n".join(lines)


def _positive_seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not v > 0.0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of seconds")
    return v


def main(argv: list[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim replay", description=__doc__.split("\n")[0])
    ap.add_argument("trace", type=Path, help="a lockstep run's trace (trace.log of build/hil/<run>)")
    ap.add_argument("--vecu", type=Path, default=None, help="virtual ECU binary (default: the recording's)")
    ap.add_argument("--channel", default="vcan0", help="SocketCAN interface (default vcan0)")
    ap.add_argument("--timeout", type=_positive_seconds, default=DEFAULT_TIMEOUT_S,
                    help=f"seconds to wait for a period's answers (default {DEFAULT_TIMEOUT_S:g})")
    ap.add_argument("--out", type=Path, default=None, help="where replay.json and ecu.log go "
                    "(default: <the trace's run directory>/replay)")
    a = ap.parse_args(argv)
    out = a.out or (a.trace.parent / "replay" if a.trace.parent != Path(".") else HIL_OUT / "replay")
    try:
        res = run(a.trace, a.vecu, a.channel, out, a.timeout)
    except (ReplayError, RigError, trace_mod.TraceError) as exc:
        ap.error(str(exc))
    print(format_result(res))
    return 0 if res.met else 1


if __name__ == "__main__":
    raise SystemExit(main())
