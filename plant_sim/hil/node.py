"""HIL plant node: the quarter-car plant on a CAN bus (python-can, any adapter), lockstep or real time.

Per sample k (t = k ms):
  1. the strut's sensors (StrutSensors: accelerometers, height, chamber pressures) read the plant ->
     PLANT_Chassis + PLANT_Actuator (plant_sim.bus.codec codec; the true state stays in the record), with
     the fault schedule applied to the encoded frames (drop, burst loss, bad CRC, frozen counter,
     out-of-range signal, sensor-fault bit);
  2. lockstep: RIG_Tick(k) follows; the node waits for the ECU's ECU_ValveCmd (wall-clock timeout);
     real time: the node runs on its own 1 ms clock and uses the newest command received;
  3. the command's CMD_Voltage is applied to the plant for the period k -> k+1, and its
     CMD_StrutActive to the strut's bypass valve: Plant.step(u, zr_dot, bypass_open=not active).
If no valid command arrives, the ECU is SILENT: the valve gets 0 V and the bypass is commanded
open, i.e. the car continues on the passive path, and the node says so on the console when it
happens and when the ECU returns. Before the first valid command the bypass is commanded open
too (nothing received = passive), and so is a real-time node whose commands time out.
Nothing is silently dropped: every frame sent, received, rejected (bad CRC/DLC), late or foreign
is counted and reported in the result.
With a key (auth_key; the rig's test key plant_sim/hil/secoc_test.key) the node runs the plant's
side of the aggregated MAC (plant_sim.bus.secoc, docs/firmware-core.md "SecOC"): after the sensor
frames of every 20th sample it sends PLANT_Auth, its tag over the frames it sent in the window, and
it checks each ECU_Auth against the ECU_ValveCmd frames it accepted since the previous one and the
freshness of its newest PLANT_Auth (counted: rx_auth_ok / unverified / fail / replay; a failure is
reported as an event). The node counts; the ECU is the one that goes passive on a failure.

Bus I/O: python-can's SocketCAN interface owns the interface (can.Bus: the CAN_RAW socket, its
binding, the kernel receive filters for ECU_ValveCmd and ECU_Status, own-message suppression).
The per-step hot path writes and reads `struct can_frame` bytes on that same socket
(`bus.socket`) with one non-blocking send/recv syscall per frame, instead of `bus.send`/`bus.recv`
(a select() before every frame, can.Message construction and ancillary-data parsing on every
read): under the TCG microVM those cost more than the frame itself. The bytes are those python-can
would write (`build_can_frame` layout: can_id, len, flags 0, len8_dlc = len, data zero-padded to
8); a frame python-can has to build (extended, remote, FD) goes through `bus.send`, a full TX queue
falls back to `bus.send(msg, timeout=0.01)` (which waits for room) and anything that is not a
plain classic data frame on receive is turned into a can.Message as python-can would.
`fast_io=False` uses bus.send/bus.recv throughout (same frames, same counters).

CLI: python -m plant_sim.hil.node --channel vcan0 --params seed --road iso8608:C:20:10:1 [--realtime]
     python -m plant_sim.hil.node --interface pcan --channel PCAN_USBBUS1 --bitrate 1000000 --realtime
(python-can's interface/channel/bitrate: any adapter python-can drives; the raw-socket fast path
below only on SocketCAN.)
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import select
import socket
import struct
import sys
import time
import dataclasses
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable, Sequence
from typing import Any, NotRequired, TypedDict

import can
import numpy as np
from can.interfaces.socketcan.socketcan import dissect_can_frame
from cantools.database.namedsignalvalue import NamedSignalValue
from cantools.typechecking import SignalValueType

from plant_sim import console
from plant_sim.bus import codec as bus
from plant_sim.bus import flags
from plant_sim.bus import secoc
from plant_sim.control import supervisor
from plant_sim.physics import roads
from plant_sim.physics.params import Params, load_params
from plant_sim.physics.plant import ActuatorKind, Plant
from plant_sim.physics.roads import Road
from plant_sim.physics.sensors import StrutFaultError, StrutSensors
from plant_sim.hil import strut_faults
from plant_sim.bus.trace import (ID_ACT, ID_CHS, ID_CMD, ID_ECU_AUTH, ID_PLANT_AUTH, ID_STATUS,  # from the DBC
                                 ID_TICK, NAMES)
from plant_sim.paths import DBC_PATH as DBC

# E2E data ID of each protected frame = its frame ID (dbc/suspension.dbc, CM_ BO_ comments)
DATA_ID = {fid: fid for fid in (ID_CMD, ID_CHS, ID_ACT, ID_STATUS)}

# Fault kinds the node applies to its own frames (others - babble, ECU kill - are the rig's; the
# actuator fault changes the node's plant).
# The attacks of issue 14 (a hostile or broken sender beside the node's own frames): masquerade
# (before each genuine frame a forged one with the counter the receiver expects next, i.e. the
# genuine frame's, on other data, valid CRC), masquerade_lead (the same, `lead` counters ahead of
# the genuine frame, default 1: the genuine stream then looks out of window to the receiver),
# counter_jump (a forged copy with counter +8 before each genuine one), counter_skip (the counter
# advances `step` per frame, default 2), sparse (only every `every`-th frame sent: 2 of 3 lost
# with every=3), slow (a sender at 1/`every` of the rate, counter +1 per frame), replay (the frame
# the node sent `lag` samples earlier, default 16, before each genuine one), tick_restart (the
# node's RIG_Tick index restarts at 0 at start and counts on from there: a plant restart),
# impersonate (a sender without the key: the genuine frame withheld, a forged one with its counter
# and a valid CRC on other data in its place, so the E2E stream is perfect and only the aggregated
# MAC can tell), auth_replay (after each genuine PLANT_Auth the previous window's is sent again).
ATTACK_FAULTS = ("masquerade", "masquerade_lead", "counter_jump", "counter_skip", "sparse", "slow", "replay", "tick_restart",
                 "impersonate", "auth_replay")
NODE_FAULTS = ("drop", "burst", "crc", "freeze", "range", "sensor", "dlc") + ATTACK_FAULTS
# actuator: the plant's actuator parameters scaled; strut_stuck / strut_drift / strut_dropout /
# strut_saturated: one strut sensor part's fault (plant_sim.hil.strut_faults: its channel in the
# params, e.g. {"kind": "strut_stuck", "start": 2, "end": 4, "channel": "body_accel"}), applied by
# the node's StrutSensors
PLANT_FAULTS = ("actuator",) + strut_faults.STRUT_FAULT_KINDS
# tick_flood / cmd_flood: cangen floods RIG_Tick / ECU_ValveCmd with random data (a random-ID
# flood that hits those IDs; a forged command is a CRC-8 match 1 time in 256)
RIG_FAULTS = ("babble", "kill_ecu", "tick_flood", "cmd_flood")
FAULT_KINDS = NODE_FAULTS + PLANT_FAULTS + RIG_FAULTS
FAULT_TARGETS = ("chassis", "actuator", "both")
# keys a fault spec may have beside kind/start/end/duration/target/every (None: the actuator's
# parameter factors, checked against the actuator when the plant is built)
FAULT_KEYS: dict[str, tuple[str, ...] | None] = {
    "babble": ("id", "gap_ms"), "tick_flood": ("gap_ms",), "cmd_flood": ("gap_ms",),
    "counter_skip": ("step",), "replay": ("lag",), "masquerade_lead": ("lead",), "actuator": None,
    **{k: strut_faults.STRUT_FAULT_KEYS for k in strut_faults.STRUT_FAULT_KINDS}}
COUNTER_JUMP = 8        # counter_jump's forged frames: out of the receiver's window (delta > 3)
REPLAY_LAG = 16         # replay's default lag: the same alive counter as the genuine frame


class _RxState(TypedDict):
    """What the receive checks leave for the step loop: the newest ECU_Status (decoded) and its
    step, its fault flags ORed since, whether the current tick was answered, and why a command
    of this period was rejected."""
    status: dict[str, Any] | None
    status_k: int
    flags_acc: int
    answered: bool
    why: NotRequired[str]


# one sample of the step loop: state, force, load pressure, measurement, u, ECU alive,
# (ST_State, ST_LoopMode), fault flags, saturated, sprung accel, step wall us, strut, bypass opening
_Row = tuple[tuple[float, float, float, float], float, float, list[float], float, float,
             tuple[float, float], int, float, float, float, float, float]


class FaultError(ValueError):
    """A fault spec that cannot be parsed or names an unknown kind/target."""

# struct can_frame (linux/can.h) as python-can's build_can_frame writes it for a classic frame:
# can_id, len, flags (0), reserved, len8_dlc (= len here), data padded to 8 bytes.
_CAN_FRAME = struct.Struct("=IBB1xB8s")
_CAN_MTU = 16
_CAN_RX_HDR = struct.Struct("=IB")     # can_id, len
_CAN_EFF_FLAG, _CAN_RTR_FLAG, _CAN_ERR_FLAG = 0x80000000, 0x40000000, 0x20000000
_CAN_FLAGS = _CAN_EFF_FLAG | _CAN_RTR_FLAG | _CAN_ERR_FLAG
_DONTWAIT = getattr(socket, "MSG_DONTWAIT", 0x40)
# per-step phases timed by the node (counters["phase_us_per_step"]): see PlantNode.run
# a value of the run's counters: a count, a measurement, a reason, rx_lost (None off SocketCAN), a
# count per message name or a time per phase
CounterValue = int | float | str | None | dict[str, int] | dict[str, float]
PHASES = ("sense", "drain", "send", "wait", "plant")


class _RxFrame:
    """A received classic data frame as the codec reads it (the attributes of can.Message it uses)."""
    __slots__ = ("arbitration_id", "data", "dlc")
    is_extended_id = False
    is_remote_frame = False
    is_error_frame = False

    def __init__(self, fid: int, data: bytes) -> None:
        self.arbitration_id, self.data, self.dlc = fid, data, len(data)


@dataclass
class Fault:
    """One fault window [start, end) in seconds of simulated time.
    kind: drop (every `every`-th frame lost), burst (all frames lost), crc (CRC byte corrupted),
          freeze (alive counter frozen), range (a signal set beyond its plausibility limit, CRC
          valid), sensor (the SensorFault bit set), dlc (frame sent one byte short),
          babble (a foreign-ID flood, run by the rig), kill_ecu (ECU process killed at start and
          restarted at end, run by the rig), actuator (the plant's actuator parameters scaled by
          the fault's params, e.g. leakage=0.1, from start to end: a worn or swapped actuator the
          controller was not designed for; the plant's state carries over); the attacks of
          ATTACK_FAULTS (node) and tick_flood / cmd_flood (rig), comment above ATTACK_FAULTS.
    target: chassis | actuator | both."""
    kind: str
    start: float
    end: float
    target: str = "both"
    every: int = 1
    params: dict = field(default_factory=dict)

    def active(self, t: float) -> bool:
        return self.start <= t < self.end

    def hits(self, frame_id: int) -> bool:
        return (self.target == "both" or (self.target == "chassis" and frame_id == ID_CHS)
                or (self.target == "actuator" and frame_id == ID_ACT))

    @staticmethod
    def from_dict(d: dict) -> "Fault":
        d = dict(d)
        kind = d.pop("kind")
        start = float(d.pop("start"))
        end = float(d.pop("end", start + float(d.pop("duration", 0.0))))
        target = d.pop("target", "both")
        every = int(d.pop("every", 1))
        return Fault(kind, start, end, target, every, d)

    def to_dict(self) -> dict:
        return dict(kind=self.kind, start=self.start, end=self.end, target=self.target,
                    every=self.every, **self.params)


# a received frame: the fast path's _RxFrame or python-can's Message
RxMessage = _RxFrame | can.Message
# what parse_faults takes: 'kind:start:end,...', a JSON string or file, Faults or their dicts
FaultSpec = str | Path | Sequence[Fault | dict[str, Any]] | None


def parse_faults(spec: FaultSpec) -> list[Fault]:
    """A list of dicts, a JSON string/file, or 'kind:start:end[:target[:every]]' items joined by ','.
    Raises FaultError naming the bad item and the valid kinds / targets."""
    try:
        faults = _parse_faults(spec)
    except (ValueError, KeyError, IndexError, TypeError) as e:
        raise FaultError(f"fault spec {str(spec)[:80]!r}: {e!r}; expected kind:start:end[:target[:every]] "
                         f"or JSON") from None
    for f in faults:
        if f.kind not in FAULT_KINDS:
            raise FaultError(f"unknown fault kind {f.kind!r}; valid: {', '.join(FAULT_KINDS)}")
        if f.target not in FAULT_TARGETS:
            raise FaultError(f"unknown fault target {f.target!r}; valid: {', '.join(FAULT_TARGETS)}")
        if not (math.isfinite(f.start) and math.isfinite(f.end) and 0.0 <= f.start < f.end):
            raise FaultError(f"fault {f.kind} window {f.start!r}..{f.end!r} s: needs 0 <= start < end, "
                             f"finite")
        if f.every < 1:
            raise FaultError(f"fault {f.kind}: every must be >= 1 (every n-th frame), got {f.every}")
        if f.kind in ("sparse", "slow") and f.every < 2:
            raise FaultError(f"fault {f.kind}: every must be >= 2 (1 of every n frames sent), got {f.every}")
        for key, lo, hi in (("step", 2, 15), ("lag", 1, 255), ("lead", 1, 15)):
            v = f.params.get(key)
            if v is not None and not (isinstance(v, int) and lo <= v <= hi):
                raise FaultError(f"fault {f.kind}: {key} must be an integer {lo}..{hi}, got {v!r}")
        keys = FAULT_KEYS.get(f.kind, ())
        if keys is None:        # the actuator's parameter factors: checked when the plant is built
            continue
        bad = sorted(k for k in f.params if k not in keys)
        if bad:
            raise FaultError(f"fault {f.kind} has no key {bad[0]!r}; its keys: kind, start, end, "
                             f"duration, target, every" + "".join(f", {k}" for k in keys))
        if f.kind in strut_faults.STRUT_FAULT_KINDS:
            try:        # a bad channel or value names itself here, before the drive
                strut_faults.to_strut_faults([f])
            except StrutFaultError as e:
                raise FaultError(str(e)) from None
    return faults


def _parse_faults(spec: FaultSpec) -> list[Fault]:
    if spec is None or spec == "":
        return []
    if isinstance(spec, (list, tuple)):
        return [f if isinstance(f, Fault) else Fault.from_dict(f) for f in spec]
    s = str(spec)
    if s.startswith("[") or s.startswith("{"):
        d = json.loads(s)
        return _parse_faults(d if isinstance(d, list) else [d])
    if Path(s).is_file():
        return _parse_faults(json.loads(Path(s).read_text()))
    out: list[Fault] = []
    for item in s.split(","):
        f = item.split(":")
        out.append(Fault(f[0], float(f[1]), float(f[2]), f[3] if len(f) > 3 else "both",
                         int(f[4]) if len(f) > 4 else 1))
    return out


class _CodecAdapter:
    """Thin adapter over plant_sim.bus.codec.Codec (the shared codec): the node calls only these."""

    def __init__(self, dbc_path: str | Path = DBC) -> None:
        self.bus = bus
        self.codec = bus.Codec(str(dbc_path))
        # the per-step encoders are the codec's own methods (no call through a wrapper):
        # sensors(the five strut readings, counter, chs_fault, act_fault) -> [(ID, bytes)] of
        # PLANT_Chassis, PLANT_Actuator; tick(k) -> (ID, bytes) of RIG_Tick(k)
        self.sensors: Callable[..., list[tuple[int, bytes]]] = self.codec.encode_sensor_frames
        self.tick: Callable[[int], tuple[int, bytes]] = self.codec.encode_tick_frame

    def decode(self, msg: RxMessage) -> dict[str, Any]:
        if isinstance(msg, _RxFrame):
            return self.codec.decode_frame(msg.arbitration_id, msg.data)
        return self.codec.decode(msg, verify=False)

    def crc(self, data: bytes, data_id: int) -> int:
        return self.bus.crc8_j1850(bytes(data), data_id)

    def check(self, msg: RxMessage) -> bool:
        """E2E check of a received frame (DLC, CRC); the caller tracks the counter sequence."""
        if isinstance(msg, _RxFrame):
            return self.codec.frame_ok(msg.arbitration_id, msg.data)
        return not self.codec.check(msg)


# What the node accepts as ECU_ValveCmd, besides its E2E check (DLC, CRC): the node checks the ECU
# as the ECU checks the plant (docs/firmware-core.md "E2E policy", AUTOSAR E2E counter states).
# - CMD_Counter: +1 per command (DBC). The reference is the counter of the newest accepted command;
#   while it is fresh (accepted within the last ECHO_MAX_AGE periods) only its successor is applied
#   (OK). A repeat (REPEATED) or a counter 1..CMD_BEHIND_MAX behind it is a second sender or a
#   replay: refused, second sender. Any other counter (WRONGSEQUENCE) is refused, counted and does
#   not move the reference (as in the core's rx.c): a forged frame with a guessed counter is never
#   followed, and the ECU's next frame is still the successor (resynchronising on a jump let one
#   forged frame be applied and the genuine stream come back as another 'jump', applied one period
#   late, with no conflict seen: the cmd_flood case of tests/hil/test_attacks.py). After a break (no
#   command accepted for ECHO_MAX_AGE periods: the start, an ECU restart) the next command sets the
#   reference; one that closes the bypass is applied from its successor on (the first command after
#   a break cannot be told from a forged one; a passive one is the safe state anyway).
# - CMD_SensorCounter (the PLANT_Chassis counter the command was computed from): a command that
#   closes the bypass (CMD_StrutActive = 1) must echo a chassis frame this node sent within the last
#   ECHO_MAX_AGE periods, the ECU's own tolerance for lost frames (DBC: ST_FltChsTimeout, 3 periods
#   + 0.5 ms); an older echo is a command computed on data the ECU itself would call stale, or
#   one that answers somebody else's sensor frames. Passive commands (the ECU's fail-safe ramp on
#   stale data) pass.
# - Lockstep: the ECU answers each RIG_Tick with exactly one command. A second CRC-valid command for
#   the same tick (unless it carries the next counter: the ECU's late answer to the tick before, then
#   its answer to this one), a repeated or a behind counter, is a second sender of ECU_ValveCmd:
#   reported (log line, event, counters) and, for CONFLICT_HOLD periods after the last sign of it, no
#   command is applied (0 V, bypass open: the passive path), since the node cannot tell which
#   sender is the ECU. Only a command the checks take ends a tick's wait.
# - What this can and cannot tell apart: CRC-8 and a 4-bit counter detect corruption, loss,
#   repetition and a sender out of sequence; they authenticate nothing. A frame with a valid CRC and
#   exactly the expected counter (a guess: 1 random CRC-valid frame in 16; a replay of a frame 16*n
#   periods old, whose echo fits too) that comes before the ECU's answer is applied for that period:
#   the ECU's answer then repeats its counter (second sender) and the hold starts, so a forged
#   command is applied for one period at most, never in two consecutive ones. Telling it apart
#   needs a per-frame MAC, which does not fit the bus; with a key the aggregated MAC catches it after
#   the fact: the next ECU_Auth does not match the window (docs/firmware-core.md "SecOC").
#   Trade-off: an attacker who gets one frame in per period keeps the strut passive (safe) for as
#   long as it does.
# - Lockstep pairing after a wait that ended without an answer (the ECU silent, restarted or late):
#   the next commands may be answers to earlier ticks, and taking one as this tick's answer shifts
#   every later command by a period (an extra sample of delay: on low_leak the TDC loop then
#   oscillates at ~170 Hz, +/-10 V within 25 ms, seen after an ECU restart in CI, 2026-12-17).
#   Until a command echoes the chassis frame of its own tick, one that echoes an older frame is
#   counted (rx_cmd_late), not applied, and the wait goes on for the genuine answer.
#   The same while forged RIG_Ticks are about and CONFLICT_HOLD periods after the last one: the
#   ECU's answers to them can leave one of its commands in flight, and taking each late answer
#   for the next tick's would keep lockstep a period behind after a flood.
# - A CRC-valid command with a signal beyond its DBC minimum/maximum (the ECU clamps: CMD_Voltage
#   +/-10 V) is a forged one (random data passes CRC-8 1 time in 256): a second sender, not applied.
# - A frame with one of the node's own IDs (PLANT_Chassis, PLANT_Actuator, RIG_Tick, PLANT_Auth) is never
#   the node's (own frames are not received): a second sender of a node ID, reported.
ECHO_MAX_AGE = 3
CMD_BEHIND_MAX = 3      # counters behind the reference that are a second sender (rx.c's window)
CONFLICT_HOLD = 20       # periods, the ECU's 20 ms qualification after a fault
# frames read before a period's sensor frames: bounded, so a flood cannot hold the loop (the rest
# stays queued or overflows the socket, and an overflow is counted: rx_lost)
DRAIN_MAX = 64
# SO_RXQ_OVFL (linux/asm-generic/socket.h; Python's socket module has no name for it): each
# received frame carries the socket's count of frames dropped for a full receive queue
_SO_RXQ_OVFL = 40
_OVFL_CMSG = struct.Struct("=I")
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)

# python-can's adapter selection (`can.Bus(interface=..., channel=..., bitrate=...)`): the raw-socket
# fast path exists only on SocketCAN, every other interface goes through python-can's API.
SOCKETCAN = "socketcan"
DEFAULT_INTERFACE, DEFAULT_CHANNEL = SOCKETCAN, "vcan0"
INTERFACES = tuple(sorted(can.VALID_INTERFACES))
# what the node receives (kernel filters on SocketCAN, python-can's elsewhere): the ECU's frames,
# and its own IDs, which only another sender can put there (own frames are not received)
OWN_IDS = (ID_CHS, ID_ACT, ID_TICK, ID_PLANT_AUTH)
RX_FILTERS = [{"can_id": fid, "can_mask": 0x7FF, "extended": False}
              for fid in (ID_CMD, ID_STATUS, ID_ECU_AUTH) + OWN_IDS]


class AdapterError(ValueError):
    """A python-can interface that does not exist or a bus that could not be opened."""


def open_bus(interface: str = DEFAULT_INTERFACE, channel: str = DEFAULT_CHANNEL,
             bitrate: int | None = None) -> can.BusABC:
    """The node's python-can bus on any adapter (`--interface pcan --channel PCAN_USBBUS1
    --bitrate 1000000`, `--interface virtual` in tests). On SocketCAN the bitrate belongs to the
    interface (`ip link set can0 type can bitrate 1000000`), so python-can is not given one."""
    if interface not in INTERFACES:
        raise AdapterError(f"unknown python-can interface {interface!r}; valid: {', '.join(INTERFACES)}")
    # adapter options are python-can's **kwargs (typed Any there)
    kw: dict[str, Any] = {} if bitrate is None or interface == SOCKETCAN else {"bitrate": int(bitrate)}
    try:
        return can.Bus(interface=interface, channel=channel, receive_own_messages=False,
                       can_filters=RX_FILTERS, **kw)
    except (can.CanError, OSError, ImportError, ValueError) as e:
        raise AdapterError(f"cannot open {interface} channel {channel!r}: {e}") from None


def add_bus_arguments(ap: argparse.ArgumentParser, channel: str = DEFAULT_CHANNEL) -> None:
    """--interface / --channel / --bitrate, python-can's names for the adapter (node and rig)."""
    ap.add_argument("--interface", default=DEFAULT_INTERFACE, choices=INTERFACES, metavar="NAME",
                    help=f"python-can interface (default {DEFAULT_INTERFACE}; e.g. pcan, kvaser, "
                         f"vector, slcan, gs_usb, virtual)")
    ap.add_argument("--channel", "--iface", default=channel,
                    help=f"the interface's channel (default {channel}; e.g. can0, PCAN_USBBUS1)")
    ap.add_argument("--bitrate", type=int, default=None,
                    help="bit/s for adapters python-can configures (e.g. 1000000); SocketCAN "
                         "interfaces get theirs from ip link")


class PlantNode:
    def __init__(self, params: Params | str | Path, road: Road, channel: str = DEFAULT_CHANNEL, realtime: bool = False,
                 seed: int = 7, faults: FaultSpec = None, actuator: ActuatorKind = "hydraulic", ecu_timeout_s: float = 2.0,
                 silent_timeout_s: float = 0.003,
                 log: Callable[[str], None] | None = None, progress_s: float = 1.0,
                 fast_io: bool = True, interface: str = DEFAULT_INTERFACE,
                 bitrate: int | None = None, auth_key: bytes | None = None) -> None:
        self.can = can
        self.params = load_params(params) if isinstance(params, (str, Path)) else params
        self.road = road
        self.iface = channel
        self.interface = interface
        self.realtime = realtime
        self.faults = parse_faults(faults)
        self._node_faults = [f for f in self.faults if f.kind in NODE_FAULTS]
        self.plant = Plant(self.params, dt=1e-3, actuator=actuator)
        self._actuator_kind = actuator
        self._plant_swaps = self._plant_fault_steps()
        # every bypass level's matrices before the drive, not inside its timed steps (the module
        # cache keeps them for the plants an actuator fault swaps in)
        self.plant.discretise_levels()
        for swap_params in {id(sp): sp for sp, _ in self._plant_swaps.values()}.values():
            Plant(swap_params, dt=1e-3, actuator=actuator).discretise_levels()
        # the strut_* faults' windows are their StrutFaults' onset/end (sample k is t = k ms)
        self.sensors = StrutSensors(self.params, seed, faults=strut_faults.to_strut_faults(self.faults, self.params))
        self.codec = _CodecAdapter()
        self.ecu_timeout_s = ecu_timeout_s          # wait for a command while the ECU is alive
        self.silent_timeout_s = silent_timeout_s    # ... and while it is silent (poll for return)
        self.log = log or (lambda s: print(s, file=sys.stderr, flush=True))
        self.progress_s = progress_s
        self.max_behind_s = 10.0    # real time: stop (loudly) when this far behind the wall clock
        self.bus = open_bus(interface, channel, bitrate)
        # hot path on python-can's own SocketCAN socket (module docstring); any other adapter:
        # python-can's API
        self._sock: socket.socket | None = (getattr(self.bus, "socket", None)
                                            if fast_io and interface == SOCKETCAN else None)
        self.fast_io = self._sock is not None
        if self._sock is not None:
            self._poll = select.poll()
            self._poll.register(self._sock, select.POLLIN)
            self._sock.setsockopt(socket.SOL_SOCKET, _SO_RXQ_OVFL, 1)
            # python-can's receive timestamps are not read on this path: without them a frame
            # comes with no ancillary data (but a nonzero drop count)
            self._sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 0)
            # room for python-can's SO_TIMESTAMPNS (a struct timespec) and the overflow count
            self._anc_size = socket.CMSG_SPACE(16) + socket.CMSG_SPACE(_OVFL_CMSG.size)
        # rx_frames_*: every frame received per ID, whatever became of it (the trace check's count);
        # rx_cmd: commands accepted; rx_cmd_bad: E2E (DLC, CRC) failed; rx_cmd_repeated /
        # rx_cmd_behind / rx_cmd_counter_jumps / rx_cmd_extra / rx_cmd_echo_stale /
        # rx_cmd_in_conflict / rx_cmd_implausible / rx_cmd_late: rejected by the checks above;
        # rx_cmd_resync: references set after a break;
        # rx_lost: frames the kernel dropped for a full receive queue (SocketCAN only: the run's
        # counters give None elsewhere); second_sender_frames per message name
        self.c: dict[str, int] = dict(sent_chs=0, sent_act=0, sent_tick=0, dropped_by_fault=0, corrupted_crc=0,
                      frozen_counter=0, out_of_range=0, short_dlc=0, sensor_fault_frames=0, attack_frames=0,
                      rx_cmd=0, rx_cmd_bad=0, rx_cmd_stale=0, rx_cmd_extra=0, rx_cmd_repeated=0,
                      rx_cmd_counter_jumps=0, rx_cmd_echo_stale=0, rx_cmd_in_conflict=0, rx_cmd_implausible=0,
                      rx_cmd_behind=0, rx_cmd_resync=0, rx_cmd_late=0,
                      rx_status=0, rx_status_bad=0, rx_status_repeated=0, rx_status_extra=0,
                      rx_other=0, **({"rx_lost": 0} if self.fast_io else {}),
                      sent_auth=0, rx_auth_ok=0, rx_auth_unverified=0, rx_auth_fail=0, rx_auth_replay=0,
                      rx_auth_missing=0,
                      conflict_steps=0, tx_errors=0, silent_steps=0, silent_episodes=0, overruns=0,
                      **{f"rx_frames_{NAMES[fid]}": 0 for fid in (ID_CMD, ID_STATUS, ID_ECU_AUTH) + OWN_IDS})
        self.second_sender_frames = {NAMES[fid]: 0 for fid in (ID_CMD, ID_STATUS) + OWN_IDS}
        # the aggregated MAC (module docstring): windows of the DBC's cycle times, the ECU side's
        # miss bound from supervisor.toml
        db = self.codec.codec.db
        cyc: dict[int, int] = {}
        for fid in (ID_CHS, ID_CMD, ID_PLANT_AUTH, ID_ECU_AUTH):
            ms = db.get_message_by_frame_id(fid).cycle_time
            if not ms:
                raise bus.BusError(f"{NAMES[fid]}: no GenMsgCycleTime in the DBC")
            cyc[fid] = int(ms)
        self.auth_window = cyc[ID_PLANT_AUTH] // cyc[ID_CHS]      # samples per PLANT_Auth
        self._auth_tx = secoc.WindowMac(auth_key) if auth_key is not None else None
        self._auth_rx = (secoc.WindowVerifier(auth_key, {ID_CMD: cyc[ID_ECU_AUTH] // cyc[ID_CMD]},
                                              supervisor.load().rx.auth_miss_windows)
                         if auth_key is not None else None)
        self._auth_fresh = 0                      # freshness of the next PLANT_Auth
        self._auth_sent: tuple[int, bytes] | None = None   # the newest PLANT_Auth (auth_replay's copy)
        self.events: list[dict] = []
        # receive-side state of the checks (module comment above ECHO_MAX_AGE)
        self._chs_sent_k = [-(1 << 30)] * 16     # step at which each chassis counter value was sent last
        self._tick_sent = -1                     # index of the newest RIG_Tick sent (lockstep)
        self._cmd_ctr: int | None = None          # counters of the newest accepted command / status
        self._st_ctr: int | None = None
        self._cmd_tick = self._st_tick = -2      # tick the newest accepted command / status answered
        self._conflict_until = -1                # no command applied before this step
        self._repair = False                     # lockstep: a wait ended unanswered, pairing unsure
        self._tick_conflict_until = -1           # lockstep: forged RIG_Ticks, pairing unsure before this step
        self._cmd_range = {sg.name: (float(sg.minimum), float(sg.maximum)) for sg in
                           self.codec.codec.db.get_message_by_frame_id(ID_CMD).signals
                           if sg.minimum is not None and sg.maximum is not None}
        self._reported: set = set()
        self._stop_reason: str | None = None     # stop(): end the drive at the next step
        # attacks: the steps at which the tick index restarts, the genuine frames of the last
        # samples (replay; None without a replay attack: nothing kept)
        self._tick_restarts = sorted(int(round(f.start * 1000)) for f in self.faults if f.kind == "tick_restart")
        lags = [int(f.params.get("lag", REPLAY_LAG)) for f in self.faults if f.kind == "replay"]
        self._sent_history: deque[dict[int, bytes]] | None = deque(maxlen=max(lags) + 1) if lags else None

    # ------------------------------------------------------------------ frames
    def _send(self, fid: int, data: bytes) -> bool:
        """Send the classic 11-bit data frame (fid, data); False (counted, logged) if it failed."""
        sock = self._sock
        if sock is not None:
            try:
                # one syscall: the bytes python-can's build_can_frame makes for this frame
                if sock.send(_CAN_FRAME.pack(fid, len(data), 0, len(data), data), _DONTWAIT) == _CAN_MTU:
                    return True
            except OSError:
                pass            # TX queue full (ENOBUFS/EAGAIN): python-can waits for room below
        try:
            self.bus.send(self.can.Message(arbitration_id=fid, data=data, is_extended_id=False),
                          timeout=0.01)
            return True
        except self.can.CanError as e:
            self.c["tx_errors"] += 1
            self.log(f"node: send of 0x{fid:03X} failed: {e}")
            return False

    def _recv_now(self) -> RxMessage | None:
        """The next received frame if one is queued, else None (never blocks)."""
        sock = self._sock
        if sock is None:
            return self.bus.recv(0.0)
        if not self._poll.poll(0):      # cheaper than a recv that raises BlockingIOError
            return None
        return self._recv_ready()

    def _recv_ready(self) -> RxMessage | None:
        """Read the frame poll() said is queued (None if it is gone); its SO_RXQ_OVFL count
        updates rx_lost."""
        sock = self._sock
        assert sock is not None, "fast I/O only: poll() said the socket has a frame"
        try:
            buf, anc, _, _ = sock.recvmsg(72, self._anc_size, _DONTWAIT)
        except BlockingIOError:
            return None
        except OSError as e:
            raise self.can.CanOperationError(f"Error receiving: {e.strerror}", e.errno) from e
        for level, kind, data in anc:
            if level == socket.SOL_SOCKET and kind == _SO_RXQ_OVFL:
                self.c["rx_lost"] = _OVFL_CMSG.unpack_from(data)[0]
        return self._frame_from(buf)

    def _recv_wait(self, timeout: float) -> RxMessage | None:
        """The next received frame within `timeout` s of wall time, else None."""
        if self._sock is None:
            return self.bus.recv(timeout)
        if not self._poll.poll(max(1, math.ceil(timeout * 1000.0))):
            return None
        return self._recv_ready()

    def _frame_from(self, buf: bytes) -> RxMessage:
        can_id, n = _CAN_RX_HDR.unpack_from(buf)
        if len(buf) == _CAN_MTU and not can_id & _CAN_FLAGS and n <= 8:
            return _RxFrame(can_id, buf[8:8 + n])
        # anything else: a can.Message as python-can's capture_message builds it
        cid, dlc, flags, data = dissect_can_frame(buf)
        ext = bool(cid & _CAN_EFF_FLAG)
        return self.can.Message(arbitration_id=cid & (0x1FFFFFFF if ext else 0x7FF),
                                is_extended_id=ext, is_remote_frame=bool(cid & _CAN_RTR_FLAG),
                                is_error_frame=bool(cid & _CAN_ERR_FLAG), is_fd=len(buf) > _CAN_MTU,
                                dlc=dlc, data=data, channel=self.iface)

    def _plant_fault_steps(self) -> dict[int, tuple[Params, str]]:
        """{step: (params, label)} at which an actuator fault swaps the plant in or back out."""
        steps: dict[int, tuple[Params, str]] = {}
        for f in self.faults:
            if f.kind != "actuator":      # the strut_* kinds act in StrutSensors
                continue
            act = self.params.actuator
            bad = sorted(k for k in f.params if not hasattr(act, k))
            if bad or not f.params:
                raise FaultError(f"actuator fault needs factors of actuator parameters "
                                 f"(e.g. leakage=0.1), got {f.params or 'none'}")
            scaled = dataclasses.replace(act, **{k: getattr(act, k) * float(v) for k, v in f.params.items()})
            label = ", ".join(f"{k} x{float(v):g}" for k, v in f.params.items())
            steps[int(round(f.start * 1000))] = (dataclasses.replace(self.params, actuator=scaled), label)
            steps[int(round(f.end * 1000))] = (self.params, "nominal actuator")
        return steps

    def _swap_plant(self, params: Params, label: str, t: float) -> None:
        """Replace the plant's actuator mid-run; suspension state and load pressure carry over."""
        old = self.plant
        new = Plant(params, dt=1e-3, actuator=self._actuator_kind)
        new.reset(old.x, old.p_load, bypass_opening=old.bypass_opening)
        new.events = dict(old.events)       # the run's event counters continue
        self.plant = new
        self.log(f"node: t={t:.3f} s: actuator now {label}")
        self.events.append(dict(t=t, event="actuator", actuator=label))

    def _sensor_frames(self, k: int, t: float) -> tuple[list[float], list[tuple[int, bytes]]]:
        """(the strut's five readings (StrutSensors.measure_values), [(ID, bytes) to send]) of
        sample k, faults applied."""
        meas = self.sensors.measure_values(self.plant)
        active = [f for f in self._node_faults if f.active(t)] if self._node_faults else None
        if not active:   # the usual step: no node fault to apply, the codec's frames go as they are
            frames = self.codec.sensors(meas, k & 0xF)
            if self._sent_history is not None:
                self._sent_history.append(dict(frames))
            if self._auth_tx is not None:
                for fid, payload in frames:
                    self._auth_tx.absorb(fid, payload)
            return meas, frames
        chs_bad = any(f.kind == "sensor" and f.target in ("chassis", "both") for f in active)
        act_bad = any(f.kind == "sensor" and f.target in ("actuator", "both") for f in active)
        counter = k & 0xF
        frozen = [f for f in active if f.kind == "freeze"]
        msgs = self.codec.sensors(meas, counter, chs_bad, act_bad)
        if self._sent_history is not None:
            self._sent_history.append(dict(msgs))
        out = []
        for fid, raw in msgs:
            data = bytearray(raw)
            resign = False
            if chs_bad and fid == ID_CHS or act_bad and fid == ID_ACT:
                self.c["sensor_fault_frames"] += 1
            for f in frozen:
                if f.hits(fid):
                    fc = int(round(f.start * 1000)) & 0xF
                    data[1] = (data[1] & 0xF0) | fc
                    resign = True
                    self.c["frozen_counter"] += 1
            for f in active:
                if f.kind == "range" and f.hits(fid):
                    # beyond plausibility (the DBC minimum/maximum), inside the field: raw 0x7FFF in the
                    # first sensor signal's bytes (CHS_BodyAccel 118.9 m/s^2) or ACT_PressureB's (280 MPa)
                    if fid == ID_CHS:
                        data[2], data[3] = 0xFF, 0x7F
                    else:
                        data[4], data[5] = 0xFF, 0x7F
                    resign = True
                    self.c["out_of_range"] += 1
            if resign:
                data[0] = self.codec.crc(bytes(data[1:]), DATA_ID[fid])
            drop = False
            for f in active:
                if f.kind in ("drop", "burst") and f.hits(fid):
                    if f.kind == "burst" or (k - int(round(f.start * 1000))) % max(f.every, 1) == 0:
                        drop = True
                if f.kind == "crc" and f.hits(fid):
                    data[0] ^= 0x5A
                    self.c["corrupted_crc"] += 1
                if f.kind == "dlc" and f.hits(fid):
                    data = data[:-1]
                    self.c["short_dlc"] += 1
            withheld = suppressed = False
            for f in active:
                if f.kind in ATTACK_FAULTS and f.hits(fid):
                    forged, drop_it = self._attack(f, fid, data, k)
                    out.extend(forged)
                    withheld |= drop_it
                    suppressed |= drop_it and f.kind == "impersonate"
            # the plant's tag covers the frames it sent, as sent: also those the bus lost (drop,
            # burst) or an impersonator suppressed, not those a broken sender never sent (sparse,
            # slow)
            if self._auth_tx is not None and (suppressed or not withheld):
                self._auth_tx.absorb(fid, bytes(data))
            drop |= withheld
            if drop:
                self.c["dropped_by_fault"] += 1
                continue
            out.append((fid, bytes(data)))
        return meas, out

    def _resign(self, fid: int, data: bytearray, counter: int | None = None) -> bytes:
        """data with its alive counter set (if given) and a valid CRC: what any sender can make."""
        if counter is not None:
            data[1] = (data[1] & 0xF0) | (counter & 0x0F)
        data[0] = self.codec.crc(bytes(data[1:]), DATA_ID[fid])
        return bytes(data)

    def _attack(self, f: Fault, fid: int, data: bytearray, k: int) -> tuple[list[tuple[int, bytes]], bool]:
        """One attack of ATTACK_FAULTS on the node's frame `data` (edited in place) of sample k:
        (forged frames sent before it, whether the genuine frame is withheld)."""
        i = k - int(round(f.start * 1000))        # samples since the attack started
        ctr = data[1] & 0x0F
        forged: list[tuple[int, bytes]] = []
        if f.kind in ("masquerade", "masquerade_lead"):     # first, on other data (one LSB of the first sensor signal)
            fake = bytearray(data)
            fake[2] ^= 0x01
            lead = int(f.params.get("lead", 1)) if f.kind == "masquerade_lead" else 0
            forged.append((fid, self._resign(fid, fake, ctr + lead)))
        elif f.kind == "counter_jump":
            forged.append((fid, self._resign(fid, bytearray(data), ctr + COUNTER_JUMP)))
        elif f.kind == "replay":
            lag = int(f.params.get("lag", REPLAY_LAG))
            hist = self._sent_history
            if hist is not None and len(hist) > lag:
                forged.append((fid, hist[-1 - lag][fid]))
        elif f.kind == "counter_skip":
            step = int(f.params.get("step", 2))
            data[:] = self._resign(fid, data, (k - i) + step * i)
        elif f.kind == "impersonate":
            fake = bytearray(data)
            fake[2] ^= 0x01
            forged.append((fid, self._resign(fid, fake, ctr)))
            self.c["attack_frames"] += 1
            return forged, True
        elif f.kind in ("sparse", "slow"):
            if i % f.every:
                return forged, True
            if f.kind == "slow":
                data[:] = self._resign(fid, data, (k - i) + i // f.every)
        self.c["attack_frames"] += len(forged)
        return forged, False

    def _tick_index(self, k: int) -> int:
        """The RIG_Tick index the node sends at step k: k, or k minus the step of the newest
        tick_restart at or before k (the index restarted at 0 there)."""
        ks = max((s for s in self._tick_restarts if s <= k), default=0)
        return k - ks

    def _handle_rx(self, msg: RxMessage, k: int, st: _RxState) -> dict[str, Any] | None:
        """Classify one received frame; returns the command dict for an accepted ECU_ValveCmd.
        st["answered"] is set when a CRC-valid command in the ECU's sequence answers the current
        tick, accepted or not (lockstep: the wait for this tick is over)."""
        fid = msg.arbitration_id
        c = self.c
        if fid == ID_CMD:
            c["rx_frames_ECU_ValveCmd"] += 1
            if not self.codec.check(msg):
                c["rx_cmd_bad"] += 1
                return None
            return self._check_cmd(self.codec.decode(msg), k, st, bytes(msg.data))
        if fid == ID_ECU_AUTH:
            c["rx_frames_ECU_Auth"] += 1
            self._check_ecu_auth(msg, k)
            return None
        if fid == ID_STATUS:
            c["rx_frames_ECU_Status"] += 1
            if not self.codec.check(msg):
                c["rx_status_bad"] += 1
                return None
            d = self.codec.decode(msg)
            ctr = int(d["ST_Counter"])
            succ = self._st_ctr is not None and ctr == (self._st_ctr + 1) & 0x0F
            if ctr == self._st_ctr and self._tick_sent - self._st_tick <= 1 or (
                    not self.realtime and self._st_tick == self._tick_sent and not succ):
                c["rx_status_repeated" if ctr == self._st_ctr else "rx_status_extra"] += 1
                self._second_sender(fid, k, "repeated ST_Counter" if ctr == self._st_ctr
                                    else "two ECU_Status for one RIG_Tick")
                return None
            self._st_ctr, self._st_tick = ctr, self._tick_sent
            c["rx_status"] += 1
            st["status"] = d
            st["status_k"] = k
            st["flags_acc"] |= flags.word(d)
            return None
        if fid in OWN_IDS:
            c[f"rx_frames_{NAMES[fid]}"] += 1
            self._second_sender(fid, k, "a frame with the plant node's own ID")
            return None
        c["rx_other"] += 1
        return None

    def _check_cmd(self, d: dict[str, Any], k: int, st: _RxState, raw: bytes = b"") -> dict[str, Any] | None:
        """Counter, one-per-tick and sensor-echo checks of a CRC-valid ECU_ValveCmd (module
        comment above ECHO_MAX_AGE); returns d if the command is to be applied. A command in the
        ECU's sequence (raw: its payload) joins the window of the ECU's MAC (after a break the
        window restarts: the ECU's frames before it are not the ones the next ECU_Auth covers)."""
        c = self.c
        # beyond the DBC's minimum/maximum: not a command the ECU sends (it clamps), so a forged
        # one that passed CRC-8 (1 random frame in 256): a second sender, never applied
        bad = next((name for name, (lo, hi) in self._cmd_range.items() if not lo <= float(d[name]) <= hi), None)
        if bad is not None:
            c["rx_cmd_implausible"] += 1
            self._second_sender(ID_CMD, k, f"{bad} outside the DBC's range")   # reported once
            return None
        ctr = int(d["CMD_Counter"])
        tick = k if self.realtime else self._tick_sent
        ref = self._cmd_ctr
        resync = ref is None or tick - self._cmd_tick > ECHO_MAX_AGE
        if ref is not None and not resync:
            delta = (ctr - ref) & 0x0F
            if delta == 0 or delta > 0x0F - CMD_BEHIND_MAX:
                c["rx_cmd_repeated" if delta == 0 else "rx_cmd_behind"] += 1
                self._second_sender(ID_CMD, k, "repeated CMD_Counter" if delta == 0
                                    else "CMD_Counter behind the newest accepted")
                return None
            if delta != 1:
                # a second command for one tick is another sender; a jump is refused and the
                # reference kept, so the ECU's next frame is still its successor
                if not self.realtime and self._cmd_tick == tick:
                    c["rx_cmd_extra"] += 1
                    self._second_sender(ID_CMD, k, "two ECU_ValveCmd for one RIG_Tick")
                    return None
                c["rx_cmd_counter_jumps"] += 1
                self._report(k, "cmd_counter_jump", f"ECU_ValveCmd's CMD_Counter jumped {ref} -> "
                             f"{ctr}: refused (the counter it follows is kept; commands like it are counted)")
                return None
            # delta 1: this tick's answer, or (the same tick) the ECU catching up: its answer to
            # the tick before came after the node's wait
        self._cmd_ctr, self._cmd_tick = ctr, tick
        if resync:
            c["rx_cmd_resync"] += 1
        if self._auth_rx is not None:
            if resync:
                self._auth_rx.restart_window()
            if self._auth_rx.absorb(ID_CMD, raw) is secoc.Verdict.MISSING:
                c["rx_auth_missing"] += 1
                self._report(k, "auth_ecu_missing", "no ECU_Auth verified for the commands of "
                             f"{supervisor.load().rx.auth_miss_windows} windows")
        if (self._repair or (not self.realtime and k < self._tick_conflict_until)) and \
                tick - self._chs_sent_k[int(d["CMD_SensorCounter"])] != 0:
            c["rx_cmd_late"] += 1        # the ECU's answer to an earlier tick: wait on for this one's
            return None
        # only now is it this tick's answer; a second sender's frame must not end the wait for
        # the genuine one (a flood would otherwise run the node ahead of the ECU)
        st["answered"] = True
        if resync and int(d["CMD_StrutActive"]) == 1:
            st["why"] = "a first ECU_ValveCmd after a break closes the bypass: applied from its successor on"
            return None
        if int(d["CMD_StrutActive"]) == 1 and tick - self._chs_sent_k[int(d["CMD_SensorCounter"])] > ECHO_MAX_AGE:
            c["rx_cmd_echo_stale"] += 1
            self._report(k, "cmd_echo_stale", f"ECU_ValveCmd closes the bypass on CMD_SensorCounter "
                         f"{int(d['CMD_SensorCounter'])}, no PLANT_Chassis of the last {ECHO_MAX_AGE} "
                         f"periods; commands like it are not applied")
            st["why"] = "its command echoes no recent PLANT_Chassis"
            return None
        if k < self._conflict_until:
            c["rx_cmd_in_conflict"] += 1
            st["why"] = "a second sender of ECU_ValveCmd"
            return None
        c["rx_cmd"] += 1
        return d

    def _check_ecu_auth(self, msg: RxMessage, k: int) -> None:
        """The ECU's aggregated MAC: its tag over the commands accepted since the previous one,
        with the freshness of the node's newest PLANT_Auth (an older or repeated one: a replay)."""
        rx = self._auth_rx
        if rx is None:
            self.c["rx_other"] += 1
            return
        if len(msg.data) != self.codec.codec.db.get_message_by_frame_id(ID_ECU_AUTH).length:
            self.c["rx_auth_fail"] += 1
            self._report(k, "auth_ecu_fail", f"ECU_Auth of {len(msg.data)} bytes")
            return
        d = self.codec.codec.decode_frame(ID_ECU_AUTH, bytes(msg.data))
        v = rx.check(int(d["EAU_Tag"]), int(d["EAU_Freshness"]), expected=(self._auth_fresh - 1) % secoc.FRESHNESS_MODULO)
        self.c[f"rx_auth_{v.value}"] += 1
        if v in (secoc.Verdict.FAIL, secoc.Verdict.REPLAY):
            self._report(k, f"auth_ecu_{v.value}", f"ECU_Auth {v.value}: the ECU_ValveCmd frames accepted "
                         f"in the window are not all the ECU's" if v is secoc.Verdict.FAIL else
                         f"ECU_Auth {v.value}: freshness {int(d['EAU_Freshness'])} answers no current PLANT_Auth")

    def _send_auth(self, k: int, t: float) -> None:
        """PLANT_Auth after the sensor frames of the window's last sample; auth_replay sends the
        previous window's again after it."""
        assert self._auth_tx is not None
        fr = self._auth_fresh
        fid, data = self.codec.codec.encode_frame("PLANT_Auth", {"PAU_Tag": self._auth_tx.seal(fr), "PAU_Freshness": fr})
        self._auth_fresh = (fr + 1) % secoc.FRESHNESS_MODULO
        if self._send(fid, data):
            self.c["sent_auth"] += 1
        prev, self._auth_sent = self._auth_sent, (fid, data)
        if prev is not None and any(f.kind == "auth_replay" and f.active(t) for f in self._node_faults):
            if self._send(*prev):
                self.c["attack_frames"] += 1
                self.c["sent_auth"] += 1

    def _second_sender(self, fid: int, k: int, why: str) -> None:
        """Count (and report once per ID and reason) a sign of a second sender of `fid`; for
        ECU_ValveCmd, hold the passive path for CONFLICT_HOLD periods; for RIG_Tick, pair the
        ECU's commands with their ticks by the chassis frame they echo for as long."""
        name = NAMES[fid]
        self.second_sender_frames[name] += 1
        if fid == ID_CMD:
            self._conflict_until = k + CONFLICT_HOLD
        elif fid == ID_TICK:
            self._tick_conflict_until = k + CONFLICT_HOLD
        self._report(k, "second_sender", f"a second sender of {name} (0x{fid:03X}): {why}"
                     + ("; no command applied while it lasts (valve 0 V, bypass open)" if fid == ID_CMD else ""),
                     id=name, why=why)

    def _report(self, k: int, event: str, text: str, **kw: str) -> None:
        """Log and record an event the first time (event, kw) happens; later ones are counted."""
        key = (event, tuple(sorted(kw.items())))
        if key in self._reported:
            return
        self._reported.add(key)
        self.log(f"node: t={k * 1e-3:.3f} s: {text}")
        self.events.append(dict(t=k * 1e-3, event=event, **kw))

    def stop(self, reason: str) -> None:
        """End a running drive at its next step (a signal, a participant that died); the result
        is that of the steps done, counters["stopped"] = reason."""
        self._stop_reason = reason

    # ------------------------------------------------------------------ main loop
    def run(self, duration: float | None = None,
            on_step: Callable[[int, float], None] | None = None) -> dict[str, Any]:
        """Drive `duration` s (default: the whole road); returns records, counters, events.
        The cyclic garbage collector is paused for the drive (the loop makes no reference cycles;
        its gen-0 passes over the per-step tuples cost ~10 % of a step) and restored after."""
        gc_was_on = gc.isenabled()
        gc.disable()
        try:
            return self._run(duration, on_step)
        finally:
            if gc_was_on:
                gc.enable()

    def _run(self, duration: float | None,
             on_step: Callable[[int, float], None] | None) -> dict[str, Any]:
        road = self.road
        n = len(road.t) if duration is None else min(len(road.t), int(round(duration * 1000)))
        rec = {name: np.zeros(n) for name in (
            "t", "zr", "accel", "p_load", "u", "r", "saturated", "ecu_alive",
            "st_state", "st_flags", "st_loop_mode", "rtt_us", "step_wall_us",
            "strut", "bypass_opening")}
        # strut: the CMD_StrutActive applied for period k (1 = bypass commanded closed, 0 = open);
        # bypass_opening: the plant's bypass valve opening at the end of period k (0 closed .. 1 open)
        rec["x"] = np.zeros((n + 1, 4))       # true state at samples 0..n (as plant_sim.sim)
        rec["F"] = np.zeros(n + 1)            # true actuator force at samples 0..n
        rec["strut_meas"] = np.zeros((n, len(self.sensors.channels)))  # the readings sent (measure_values)
        rec["F_meas"] = np.zeros(n)           # the measured force Ap (pA - pB) of those readings
        # The per-step loop appends one tuple of Python floats per sample to `rows` (a numpy item
        # assignment per value costs more, ~50x so under TCG); the arrays are filled after the loop.
        rows: list[_Row] = []
        rows_append = rows.append
        # ... and the force reference and lockstep round trip of step k (set where they arrive)
        r_k = [0.0] * n
        rtt_k = [0.0] * n
        sd_seen: dict[str, Any] | None = None
        st_vals: tuple[float, float] = (-1, -1)     # ST_State, ST_LoopMode of the newest ECU_Status
        road_zr_dot = road.zr_dot.tolist()
        st: _RxState = {"status": None, "status_k": -1, "flags_acc": 0, "answered": False}
        alive = True           # assume alive until the first timeout
        silent_since = -1      # the step the current silence began (while not alive)
        u_hold = 0.0
        strut_hold = False     # nothing received = passive: the bypass is commanded open
        last_cmd_k = -1
        # a parked car's bypass solenoid is de-energised: the drive starts with the bypass open
        self.plant.reset(bypass_opening=1.0)
        t_wall0 = time.perf_counter()
        next_progress = self.progress_s
        period = 1e-3
        deadline = time.perf_counter() + period
        mode = "real time" if self.realtime else "lockstep"
        self.log(f"node: {mode} on {self.interface} {self.iface}: {n} samples ({n / 1000:.1f} s), "
                 f"params {self.params.name}, {len(self.faults)} fault window(s)")
        n_done = n
        stopped: str | None = None          # why the drive ended early, if it did
        behind_real_time = False
        ph_sense = ph_drain = ph_send = ph_wait = ph_plant = 0.0
        for k in range(n):
            t = k * 1e-3
            if self._stop_reason is not None:
                self.log(f"node: t={t:.3f} s: stopped ({self._stop_reason}) after {k} of {n} steps")
                self.events.append(dict(t=t, event="stopped", reason=self._stop_reason))
                stopped = self._stop_reason
                n_done = k
                break
            if self.realtime and k >= 100 and time.perf_counter() - t_wall0 > t + self.max_behind_s:
                self.log(f"node: t={t:.3f} s: the plant is {time.perf_counter() - t_wall0 - t:.1f} s behind "
                         f"real time ({self.c['overruns']} overruns): this machine cannot run the Python "
                         f"plant at 1 kHz; stopping the real-time run here")
                self.events.append(dict(t=t, event="behind_real_time"))
                behind_real_time = True
                n_done = k
                break
            if on_step is not None:
                on_step(k, t)
            if k in self._plant_swaps:
                self._swap_plant(*self._plant_swaps[k], t)
            w0 = time.perf_counter()
            meas, frames = self._sensor_frames(k, t)
            # drain anything left over from the previous period (late commands, status): at most
            # DRAIN_MAX frames a period, so neither a plant slower than the ECU nor a flood can
            # spin here (the rest stays queued; a socket overflow is counted in rx_lost)
            w1 = time.perf_counter()
            for _ in range(DRAIN_MAX):
                m = self._recv_now()
                if m is None:
                    break
                cmd = self._handle_rx(m, k, st)
                if cmd is not None:
                    if self.realtime:
                        u_hold = float(cmd["CMD_Voltage"])
                        strut_hold = int(cmd["CMD_StrutActive"]) == 1
                        r_k[k] = float(cmd.get("CMD_ForceRef", 0.0))
                        last_cmd_k = k
                    else:
                        self.c["rx_cmd_stale"] += 1
            w2 = time.perf_counter()
            for fid, data in frames:
                if self._send(fid, data):
                    if fid == ID_CHS:
                        self.c["sent_chs"] += 1
                        self._chs_sent_k[data[1] & 0x0F] = k     # for the command's sensor echo
                    else:
                        self.c["sent_act"] += 1
            if self._auth_tx is not None and (k + 1) % self.auth_window == 0:
                self._send_auth(k, t)
            got = None
            if not self.realtime:
                tick = self.codec.tick(self._tick_index(k) if self._tick_restarts else k)
                t_send = time.perf_counter()
                if self._send(*tick):
                    self.c["sent_tick"] += 1
                self._tick_sent = k
                st["answered"] = False
                timeout = self.ecu_timeout_s if alive else self.silent_timeout_s
                end = t_send + timeout
                while True:
                    rem = end - time.perf_counter()
                    if rem <= 0:
                        break
                    m = self._recv_wait(rem)
                    if m is None:
                        break
                    cmd = self._handle_rx(m, k, st)
                    if cmd is not None:
                        got = cmd
                        rtt_k[k] = (time.perf_counter() - t_send) * 1e6
                        break   # an ECU_Status of this step is read in the next drain
                    if st["answered"]:
                        break   # a command for this tick the checks did not accept
                self._repair = not st["answered"]   # unanswered: the next answers may be late ones
                if got is not None:
                    u_hold = float(got["CMD_Voltage"])
                    strut_hold = int(got["CMD_StrutActive"]) == 1
                    r_k[k] = float(got.get("CMD_ForceRef", 0.0))
                    last_cmd_k = k
                ok_now = got is not None
                w3 = time.perf_counter()
                ph_wait += w3 - t_send
                ph_send += t_send - w2
            else:
                w3 = time.perf_counter()
                ph_send += w3 - w2
                # real time: the ECU must have answered within the last few periods
                ok_now = last_cmd_k >= k - 3 or (k < 20 and last_cmd_k < 0 and k < 3)
            why_rx = st.pop("why", None)     # a command this period was rejected: why
            if ok_now and not alive:
                self.log(f"node: t={t:.3f} s: ECU is back (silent for {k - silent_since} ms)")
                self.events.append(dict(t=t, event="ecu_back", silent_ms=k - silent_since))
                alive = True
            elif not ok_now:
                if k < self._conflict_until:
                    self.c["conflict_steps"] += 1
                if alive:
                    why = why_rx or (
                        f"no ECU_ValveCmd within {self.ecu_timeout_s * 1e3:.0f} ms of RIG_Tick"
                        if not self.realtime else "no ECU_ValveCmd for 3 periods")
                    self.log(f"node: t={t:.3f} s: ECU SILENT ({why}); valve at 0 V, bypass open, "
                             f"car continues on the passive path")
                    self.events.append(dict(t=t, event="ecu_silent"))
                    self.c["silent_episodes"] += 1
                    silent_since = k
                    alive = False
                self.c["silent_steps"] += 1
                u_hold = 0.0
                strut_hold = False
                r_k[k] = 0.0
            u = u_hold
            plant = self.plant
            sd = st["status"]
            if sd is not None and sd is not sd_seen:
                sd_seen = sd
                st_vals = (_num(sd.get("ST_State", -1)), _num(sd.get("ST_LoopMode", -1)))
            flags = st["flags_acc"]
            if st["status_k"] == k:
                st["flags_acc"] = 0
            x_k, F_k, p_k = plant.state, plant.force, plant.p_load
            plant.step(u, road_zr_dot[k], bypass_open=not strut_hold)
            w4 = time.perf_counter()
            rows_append((x_k, F_k, p_k, meas, u, 1.0 if ok_now else 0.0, st_vals, flags,
                         1.0 if plant.saturated else 0.0, plant.sprung_accel, (w4 - w0) * 1e6,
                         1.0 if strut_hold else 0.0, plant.bypass_opening))
            ph_sense += w1 - w0
            ph_drain += w2 - w1
            ph_plant += w4 - w3
            if self.realtime:
                now = time.perf_counter()
                if now > deadline + period:
                    self.c["overruns"] += 1
                    deadline = now + period
                else:
                    while True:
                        rem = deadline - time.perf_counter()
                        if rem <= 0:
                            break
                        if rem > 3e-4:
                            time.sleep(rem - 2.5e-4)
                    deadline += period
            if self.progress_s and t + 1e-9 >= next_progress:
                wall = time.perf_counter() - t_wall0
                self.log(f"node: t={t:5.1f} s  wall {wall:6.1f} s  ({t / wall if wall else 0:.2f}x real "
                         f"time)  ECU {'ok' if alive else 'SILENT'}  cmds {self.c['rx_cmd']}  "
                         f"status {st['status'].get('ST_State') if st['status'] else '-'}")
                next_progress += self.progress_s
        m_rows = len(rows)
        rec["r"][:] = r_k
        rec["rtt_us"][:] = rtt_k
        rec["t"][:m_rows] = np.arange(m_rows) * 1e-3      # = k * 1e-3, as t in the loop
        rec["zr"][:m_rows] = road.zr[:m_rows]
        if m_rows:
            (c_x, c_F, c_p, c_meas, c_u, c_alive, c_st, c_flags, c_sat, c_acc, c_wall, c_strut,
             c_byp) = zip(*rows)
            rec["x"][:m_rows] = c_x
            rec["F"][:m_rows] = c_F
            rec["p_load"][:m_rows] = c_p
            meas_a = np.array(c_meas, dtype=float)
            rec["strut_meas"][:m_rows] = meas_a
            rec["F_meas"][:m_rows] = self.params.actuator.Ap * (meas_a[:, 3] - meas_a[:, 4])
            rec["u"][:m_rows] = c_u
            rec["ecu_alive"][:m_rows] = c_alive
            st_a = np.array(c_st, dtype=float)
            rec["st_state"][:m_rows] = st_a[:, 0]
            rec["st_loop_mode"][:m_rows] = st_a[:, 1]
            rec["st_flags"][:m_rows] = c_flags
            rec["saturated"][:m_rows] = c_sat
            rec["accel"][:m_rows] = c_acc
            rec["step_wall_us"][:m_rows] = c_wall
            rec["strut"][:m_rows] = c_strut
            rec["bypass_opening"][:m_rows] = c_byp
        del rows
        if n_done < n:
            for key in list(rec):
                rec[key] = rec[key][:n_done + 1] if key in ("x", "F") else rec[key][:n_done]
            n = n_done
        rec["x"][n] = self.plant.state
        rec["F"][n] = self.plant.force
        wall = time.perf_counter() - t_wall0
        # collect what is still in flight (last command/status), so the counts match the trace
        time.sleep(0.05)
        t_end = time.perf_counter() + 1.0    # bounded: a real-time ECU keeps sending until stopped
        while time.perf_counter() < t_end:
            m = self._recv_now()
            if m is None:
                break
            if self._handle_rx(m, n, st) is not None:
                self.c["rx_cmd_stale"] += 1
        self.bus.shutdown()
        counters: dict[str, CounterValue] = dict(self.c)
        counters["rx_lost"] = self.c.get("rx_lost")
        counters["second_sender_frames"] = self.second_sender_frames
        if stopped is not None:
            counters["stopped"] = stopped
        if behind_real_time:
            counters["stopped_behind_real_time"] = True
        speed = (n * 1e-3) / wall if wall > 0 else math.nan
        counters.update(samples=n, wall_s=wall, sim_s=n * 1e-3, speed_vs_real_time=speed)
        # where a step's wall time goes: sense = sensors + encode (+ node faults), drain = reading
        # what is left of the previous period, send = the two sensor frames (+ RIG_Tick encode),
        # wait = RIG_Tick send -> valid ECU_ValveCmd read (the ECU's step and the scheduling/bus around it),
        # plant = recording + plant step; the remainder of wall_s is the loop itself. On one CPU a
        # woken ECU/candump may run inside any of them (a send wakes them); see docs/hil.md
        counters["phase_us_per_step"] = {name: v / n * 1e6 if n else 0.0 for name, v in zip(
            PHASES, (ph_sense, ph_drain, ph_send, ph_wait, ph_plant))}
        counters["fast_io"] = self.fast_io
        rtt = rec["rtt_us"][rec["rtt_us"] > 0]
        if rtt.size:
            counters["lockstep_rtt_us_p50"] = float(np.percentile(rtt, 50))
            counters["lockstep_rtt_us_p99"] = float(np.percentile(rtt, 99))
            counters["lockstep_rtt_us_max"] = float(rtt.max())
        if not alive:
            self.log(f"node: ECU still SILENT at the end of the run (since t={silent_since / 1000:.3f} s)")
        self.log(f"node: done: {n} samples in {wall:.1f} s wall ({speed:.2f}x "
                 f"real time); sent {self.c['sent_chs']} chassis, {self.c['sent_act']} actuator, "
                 f"{self.c['sent_tick']} ticks; {self.c['dropped_by_fault']} dropped by fault "
                 f"injection; commands {self.c['rx_cmd']} ok, {self.c['rx_cmd_bad']} bad, "
                 f"{self.c['rx_cmd_stale']} late; ECU silent for {self.c['silent_steps']} steps "
                 f"in {self.c['silent_episodes']} episode(s)")
        return dict(rec=rec, counters=counters, events=self.events,
                    faults=[f.to_dict() for f in self.faults],
                    plant_events={k: int(v) for k, v in getattr(self.plant, "events", {}).items()},
                    sensor_clips={k: int(v) for k, v in getattr(self.sensors, "saturation_counts", {}).items()})


def _num(v: SignalValueType) -> float:
    """A decoded signal as a number (a named value: its raw value; any other text: -1)."""
    if isinstance(v, NamedSignalValue):
        return float(v.value)
    try:
        return float(v)
    except (TypeError, ValueError):
        return -1.0


def main(argv: Sequence[str] | None = None) -> int:
    ap = console.ArgumentParser(prog="plant-sim node", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(ap)
    ap.add_argument("--params", default="seed")
    ap.add_argument("--road", default="iso8608:C:20:10:1")
    ap.add_argument("--seed", type=int, default=7, help="sensor noise seed (make sim uses 7)")
    ap.add_argument("--realtime", action="store_true", help="real-time mode (default lockstep)")
    ap.add_argument("--faults", default="", help="JSON list / file, or kind:start:end[:target[:every]],...")
    ap.add_argument("--ecu-timeout", type=float, default=2.0,
                    help="lockstep: wall-clock wait for a command before the ECU counts as silent, s")
    ap.add_argument("--out", help="write counters+events JSON and the record (.npz) here")
    a = ap.parse_args(argv)
    if not (math.isfinite(a.ecu_timeout) and a.ecu_timeout > 0):
        ap.error(f"--ecu-timeout {a.ecu_timeout!r}: must be > 0 s")
    try:
        road = roads.from_spec(a.road)
        node = PlantNode(a.params, road, channel=a.channel, realtime=a.realtime, seed=a.seed,
                         faults=a.faults, ecu_timeout_s=a.ecu_timeout, interface=a.interface,
                         bitrate=a.bitrate)
    except console.USER_ERRORS + (AdapterError, FaultError) as e:
        return console.fail("plant-sim node", e)
    res = node.run()
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "plant.npz", **res["rec"])
        (out / "plant.json").write_text(json.dumps(
            dict(counters=res["counters"], events=res["events"], faults=res["faults"]), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
