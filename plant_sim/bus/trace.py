"""HIL traces: read (python-can's LogReader), decode (plant_sim.bus.codec), bus load, latency,
and the exports users open: Vector ASC/BLF and a candump -L copy on simulated time.

Reading: any format python-can's `can.LogReader` opens by suffix (.log = candump -L, with or without
the R/T direction suffix of python-can and asc2log; .asc; .blf; .gz of those). Nothing is dropped:
a .log line that is not a frame (e.g. `DROPCOUNT: ...` printed by `candump -d` when the kernel
dropped frames for candump's socket, or garbage) is kept verbatim and counted (a trace with such
lines is not a complete record); an error frame (candump -e; any error class, CAN_ERR_FLAG in the
ID, which python-can's .log reader turns into a data frame unless it is a bus error) is kept in
`errors`; a CAN FD frame is kept with fd=True (the DBC's bus is classic CAN: the rig's check
fails on one). A trace with no frame at all raises TraceError.

In a lockstep trace wall time is not bus time: the load is also given per simulated time
(bus_load_pct_sim_time: bits / (number of RIG_Tick x the tick's DBC cycle time)), which is what the
same traffic puts on a real 1 kHz bus; `sim_time_messages` restamps every frame on that clock
(written as trace_sim.log by `export`), so plotting, bus-load and replay tools see the real bus.

Bus load (worst-case bit stuffing, the arithmetic of can-utils' canbusload -e for classic
11-bit data frames): bits(n) = 47 + 8n + floor((34 + 8n - 1) / 4), i.e. SOF..EOF + 3-bit
interframe space, with a stuff bit after every 4 bits of the stuffable part (SOF..CRC).
8 bytes -> 135 bits, 7 -> 125, 6 -> 115, 2 -> 75. RIG_Tick is lockstep plumbing, never
on a vehicle, so it is reported separately and excluded from the production bus load. Frame IDs,
lengths, senders and cycle times come from dbc/suspension.dbc (nothing about the bus is restated here).
"""
from __future__ import annotations

import os
import struct
import zlib
from collections import Counter
from collections.abc import Collection, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO, cast

import can
import numpy as np
from can.io.blf import BLFParseError

from plant_sim.bus.codec import Codec
from plant_sim.dbcfile import DbcError, load_dbc
from plant_sim.paths import DBC_PATH

_DB = load_dbc(DBC_PATH)
ID_CMD, ID_CHS, ID_ACT, ID_STATUS, ID_TICK = (
    _DB.get_message_by_name(name).frame_id
    for name in ("ECU_ValveCmd", "PLANT_Chassis", "PLANT_Actuator", "ECU_Status", "RIG_Tick"))
# the aggregated MAC's frames (plant_sim.bus.secoc)
ID_ECU_AUTH, ID_PLANT_AUTH = (_DB.get_message_by_name(name).frame_id for name in ("ECU_Auth", "PLANT_Auth"))
NAMES = {m.frame_id: m.name for m in _DB.messages}
DLC = {m.frame_id: m.length for m in _DB.messages}
# the lockstep clock: one RIG_Tick per simulated period (its DBC cycle time)
_TICK_CYCLE_MS = _DB.get_message_by_frame_id(ID_TICK).cycle_time
if _TICK_CYCLE_MS is None:
    raise DbcError(f"{DBC_PATH}: RIG_Tick has no cycle time (GenMsgCycleTime): no lockstep clock")
TICK_PERIOD_S = _TICK_CYCLE_MS * 1e-3
# frames the plant sends for sample k before RIG_Tick(k) (DBC senders): on the simulated clock
# they belong to period k, not to the period of the newest tick before them
_PLANT_TX = frozenset(m.frame_id for m in _DB.messages if "PLANT" in m.senders)
BITRATE = 1e6            # the bus of the DBC: 1 Mbit/s classic CAN
FILE_MODE = 0o644        # traces are readable by others
EXPORTS = ("trace.asc", "trace.blf", "trace_sim.log")


class TraceError(ValueError):
    """A trace file that cannot be read or holds no CAN frame; the message names the file."""


CAN_ERR_FLAG = 0x20000000      # linux/can.h: an error frame's can_id (error class in the low bits)


@dataclass
class Frame:
    t: float          # s, the trace's timestamp
    iface: str
    id: int           # error frames: the error class bits (linux/can/error.h)
    ext: bool
    rtr: bool
    data: bytes
    fd: bool = False  # a CAN FD frame


@dataclass
class Trace:
    frames: list[Frame]
    other_lines: list[str]     # .log lines that are not frames (DROPCOUNT, garbage), kept verbatim
    errors: list[Frame] = field(default_factory=list)    # error frames (id = error class)

    @property
    def error_frames(self) -> int:
        return len(self.errors)

    @property
    def fd_frames(self) -> int:
        return sum(1 for f in self.frames if f.fd)

    @property
    def drop_lines(self) -> list[str]:
        return [ln for ln in self.other_lines if "DROPCOUNT" in ln]

    def count(self) -> Counter[int]:
        return Counter(f.id for f in self.frames)


class _Lines:
    """The text file under a python-can reader, remembering the line it handed out last (the one
    a reader raised on)."""

    def __init__(self, fh: TextIO) -> None:
        self.fh, self.last = fh, ""

    def __iter__(self) -> Iterator[str]:
        for line in self.fh:
            self.last = line
            yield line

    def close(self) -> None:
        self.fh.close()


def _log_error_frame(line: str) -> Frame | None:
    """The error frame a candump -L line holds (CAN_ERR_FLAG in its ID), else None."""
    fields = line.split()
    cid, _, data = fields[2].partition("#") if len(fields) >= 3 else ("", "", "")
    try:
        if len(cid) != 8 or not int(cid, 16) & CAN_ERR_FLAG:
            return None
        return Frame(float(fields[0].strip("()")), fields[1], int(cid, 16) & ~CAN_ERR_FLAG, True,
                     False, bytes.fromhex(data))
    except ValueError:
        return None


def _messages(path: Path, other: list[str]) -> Iterator[tuple[can.Message, str | None]]:
    """(message, its .log line or None) for every message python-can's LogReader finds in
    `path`; for a line-based reader (candump -L .log) a line it cannot parse goes to `other` and
    reading goes on after it."""
    reader = can.LogReader(path)
    fh = getattr(reader, "file", None)
    if not isinstance(reader, can.CanutilsLogReader) or fh is None:
        with reader:
            for msg in reader:
                yield msg, None
        return
    lines = _Lines(fh)
    reader.file = cast(TextIO, lines)     # the reader only iterates over its file and closes it
    with reader:
        while True:
            try:
                for msg in reader:          # a fresh generator resumes after the bad line
                    yield msg, lines.last
                return
            except UnicodeDecodeError:
                raise TraceError(f"cannot read {str(path)!r}: not a text trace (candump -L .log)") from None
            except (ValueError, IndexError):
                other.append(lines.last.rstrip("\n"))


def read(path: str | os.PathLike[str]) -> Trace:
    """The frames of a trace file (any python-can LogReader format) and its unparseable lines.
    Raises TraceError (a ValueError) for an unknown suffix, an unreadable file or no frame."""
    path = Path(path)
    frames: list[Frame] = []
    other: list[str] = []
    errors: list[Frame] = []
    try:
        for msg, line in _messages(path, other):
            err = _log_error_frame(line) if line is not None else None
            if err is None and msg.is_error_frame:
                err = Frame(float(msg.timestamp), str(msg.channel), int(msg.arbitration_id), True,
                            False, bytes(msg.data or b""))
            if err is not None:
                errors.append(err)
                continue
            frames.append(Frame(float(msg.timestamp), str(msg.channel), int(msg.arbitration_id),
                                bool(msg.is_extended_id), bool(msg.is_remote_frame),
                                b"" if msg.is_remote_frame else bytes(msg.data), bool(msg.is_fd)))
    except TraceError:
        raise
    except OSError as exc:
        raise TraceError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    except (ValueError, BLFParseError, struct.error, zlib.error) as exc:
        # can.LogReader: an unknown suffix; a reader on a corrupt or truncated file
        raise TraceError(f"cannot read {str(path)!r}: {exc}") from None
    if not frames:
        raise TraceError(f"{path}: 0 CAN frames ({len(errors)} error frame(s), {len(other)} unparseable line(s)"
                         + (f", first: {other[0][:60]!r}" if other else "") + ")")
    return Trace(frames, other, errors)


def frame_bits_worst(dlc: int, ext: bool = False) -> int:
    """Bits on the wire of a classic data frame with worst-case stuffing, incl. 3-bit IFS."""
    if ext:
        return 67 + 8 * dlc + (54 + 8 * dlc - 1) // 4
    return 47 + 8 * dlc + (34 + 8 * dlc - 1) // 4


def nominal_bits_per_s(exclude: Collection[int] = (ID_TICK,)) -> float:
    """Worst-case bits per second of every cyclic DBC frame (GenMsgCycleTime) not in exclude."""
    return sum(frame_bits_worst(m.length, m.is_extended_frame) * 1000.0 / m.cycle_time
               for m in _DB.messages if m.frame_id not in exclude and m.cycle_time)


_IdLoad = dict[str, str | int | float]     # name, frames, load_pct of one frame ID


def bus_load(trace: Trace, bitrate: float = BITRATE,
             exclude: Collection[int] = (ID_TICK,)) -> dict[str, Any]:
    """Average bus load over the trace span, and the worst 10 ms / 100 ms windows, in percent."""
    fr = trace.frames
    if len(fr) < 2:
        return dict(bus_load_pct=0.0, bus_load_pct_with_rig=0.0, span_s=0.0)
    t = np.array([f.t for f in fr])
    bits = np.array([frame_bits_worst(len(f.data), f.ext) for f in fr], float)
    prod = np.array([f.id not in exclude for f in fr])
    span = float(t[-1] - t[0])
    out: dict[str, float | dict[str, _IdLoad]] = dict(span_s=span, frames=len(fr), bitrate=bitrate)
    out["bus_load_pct"] = 100.0 * bits[prod].sum() / (span * bitrate) if span > 0 else 0.0
    out["bus_load_pct_with_rig"] = 100.0 * bits.sum() / (span * bitrate) if span > 0 else 0.0
    per_id: dict[str, _IdLoad] = {}
    for cid in sorted(set(f.id for f in fr)):
        sel = np.array([f.id == cid for f in fr])
        per_id[f"0x{cid:03X}"] = dict(name=NAMES.get(cid, "foreign"), frames=int(sel.sum()),
                                      load_pct=100.0 * bits[sel].sum() / (span * bitrate) if span > 0 else 0.0)
    out["per_id"] = per_id
    # lockstep: the bus runs at the simulated rate, one RIG_Tick per simulated ms, so the load the
    # same traffic puts on a real-time bus is bits per simulated second
    nt = sum(1 for f in fr if f.id == ID_TICK)
    if nt:
        out["sim_span_s"] = nt * TICK_PERIOD_S
        out["bus_load_pct_sim_time"] = 100.0 * bits[prod].sum() / (nt * TICK_PERIOD_S * bitrate)
        out["bus_load_pct_sim_time_with_rig"] = 100.0 * bits.sum() / (nt * TICK_PERIOD_S * bitrate)
    # nominal production budget from the DBC's lengths and cycle times
    out["bus_load_pct_nominal"] = 100.0 * nominal_bits_per_s(exclude) / bitrate
    for win in (0.01, 0.1):
        edges = np.arange(t[0], t[-1] + win, win)
        if len(edges) > 2:
            h, _ = np.histogram(t[prod], bins=edges, weights=bits[prod])
            out[f"bus_load_pct_peak_{int(win * 1000)}ms"] = 100.0 * float(h[:-1].max() if len(h) > 1 else h.max()) / (win * bitrate)
    return out


def sim_step_tags(trace: Trace) -> np.ndarray:
    """Lockstep: the simulated step each frame belongs to = the index of the newest RIG_Tick before
    it (sensor frames of sample k come just before tick k, so they carry k-1; the ECU's answer to
    tick k carries k). 16-bit tick index unwrapped. -1 before the first tick."""
    tags = np.full(len(trace.frames), -1, dtype=np.int64)
    ext = None
    for i, f in enumerate(trace.frames):
        if f.id == ID_TICK and len(f.data) >= 2:
            idx = f.data[0] | (f.data[1] << 8)
            if ext is None:
                ext = idx
            else:
                d = (idx - (ext & 0xFFFF)) & 0xFFFF
                ext = ext + d if d < 0x8000 else ext - (0x10000 - d)
        tags[i] = -1 if ext is None else ext
    return tags


def latency(trace: Trace) -> dict:
    """Sensor-to-command latency from trace timestamps: each ECU_ValveCmd is matched to the newest
    PLANT_Chassis before it whose alive counter equals CMD_SensorCounter (byte 1 high nibble);
    also tick-to-command (lockstep). Percentiles in microseconds."""
    last_chs = {}
    last_tick = None
    lat, tick_lat = [], []
    for f in trace.frames:
        if f.id == ID_CHS and len(f.data) >= 2:
            last_chs[f.data[1] & 0x0F] = f.t
        elif f.id == ID_TICK:
            last_tick = f.t
        elif f.id == ID_CMD and len(f.data) >= 2:
            c = (f.data[1] >> 4) & 0x0F
            if c in last_chs and 0 <= f.t - last_chs[c] < 0.016:
                lat.append(f.t - last_chs[c])
            if last_tick is not None:
                tick_lat.append(f.t - last_tick)
                last_tick = None
    out = {}
    for name, arr in (("sensor_to_cmd", lat), ("tick_to_cmd", tick_lat)):
        a = np.asarray(arr) * 1e6
        if a.size:
            out[f"{name}_us_p50"] = float(np.percentile(a, 50))
            out[f"{name}_us_p99"] = float(np.percentile(a, 99))
            out[f"{name}_us_max"] = float(a.max())
            out[f"{name}_n"] = int(a.size)
    return out


def cmd_period_stats(trace: Trace) -> dict:
    """Real-time mode: spacing of consecutive ECU_ValveCmd frames (1 ms nominal); a gap > 1.5 ms
    counts as a missed 1 kHz deadline seen on the bus."""
    t = np.array([f.t for f in trace.frames if f.id == ID_CMD])
    if t.size < 2:
        return {}
    d = np.diff(t) * 1e6
    return dict(cmd_period_us_mean=float(d.mean()), cmd_period_us_p99=float(np.percentile(d, 99)),
                cmd_period_us_max=float(d.max()), cmd_missed_deadlines_on_bus=int((d > 1500).sum()),
                cmd_frames=int(t.size))


def decode_rows(trace: Trace, codec: Codec | None = None, limit: int | None = None
                ) -> Iterator[tuple[float, int, str, dict[str, Any], list[str]]]:
    """(t, id, name, signals-dict or error string) per frame, decoded with the project codec."""
    if codec is None:
        codec = Codec()
    t0 = trace.frames[0].t if trace.frames else 0.0
    for i, f in enumerate(trace.frames):
        if limit is not None and i >= limit:
            break
        msg = can.Message(arbitration_id=f.id, data=f.data, is_extended_id=f.ext)
        name = NAMES.get(f.id, "foreign")
        errs = codec.check(msg) if f.id in NAMES else ["not in the DBC"]
        try:
            sig = codec.decode(msg, verify=False) if f.id in NAMES else {}
        except Exception as e:  # noqa: BLE001 - a trace may hold anything
            sig = {}
            errs = errs + [str(e)]
        yield f.t - t0, f.id, name, sig, errs


def format_table(trace: Trace, limit: int | None = 60, ids: Collection[int] | None = None) -> str:
    lines = [f"{'t [s]':>10}  {'ID':>5}  {'message':<15}  signals"]
    for t, cid, name, sig, errs in decode_rows(trace):
        if ids and cid not in ids:
            continue
        sig_s = " ".join(f"{k}={_fmt(v)}" for k, v in sig.items())
        if errs:
            sig_s += "  !! " + "; ".join(errs)
        lines.append(f"{t:10.6f}  0x{cid:03X}  {name:<15}  {sig_s}")
        if limit is not None and len(lines) > limit:
            lines.append("...")
            break
    return "\n".join(lines)


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def summary(path: str | os.PathLike[str], tr: Trace | None = None) -> dict[str, Any]:
    """Counts, bus load, latency and command spacing of a trace file (`tr`: it, already read)."""
    tr = read(path) if tr is None else tr
    out = dict(trace=str(Path(path)), frames=len(tr.frames),
               per_id={f"0x{k:03X}": v for k, v in sorted(tr.count().items())},
               drop_lines=len(tr.drop_lines), other_lines=len(tr.other_lines),
               error_frames=tr.error_frames, fd_frames=tr.fd_frames)
    out.update(bus_load(tr))
    out.update(latency(tr))
    out.update(cmd_period_stats(tr))
    return out


# ------------------------------------------------------------------ exports
def sim_time_stamps(trace: Trace, bitrate: float = BITRATE) -> np.ndarray:
    """Timestamps of a lockstep trace on the simulated clock: period k starts at k x the tick's
    cycle time (k = RIG_Tick's unwrapped index, sim_step_tags; the plant's sensor frames of sample
    k, sent before RIG_Tick(k), belong to period k) and each frame ends as on a real bus at
    `bitrate`: it starts when its period has begun and the previous frame has left the bus, and
    takes its worst-case bits (frame_bits_worst). Raises TraceError if there is no RIG_Tick."""
    tags = sim_step_tags(trace)
    if not (tags >= 0).any():
        raise TraceError("no RIG_Tick in the trace: it has no simulated clock (a real-time run)")
    out = np.empty(len(trace.frames))
    busy_until = 0.0
    for i, (f, k) in enumerate(zip(trace.frames, tags)):
        period = k + 1 if f.id in _PLANT_TX else k
        start = max(max(int(period), 0) * TICK_PERIOD_S, busy_until)
        busy_until = start + frame_bits_worst(len(f.data), f.ext) / bitrate
        out[i] = busy_until
    return out


def messages(trace: Trace, stamps: Iterable[float] | None = None,
             channel: int | str | None = None) -> list[can.Message]:
    """The trace's frames as python-can messages (timestamps `stamps`, default the trace's)."""
    ts = [f.t for f in trace.frames] if stamps is None else stamps
    return [can.Message(timestamp=float(t), arbitration_id=f.id, is_extended_id=f.ext,
                        is_remote_frame=f.rtr, dlc=len(f.data) if not f.rtr else 0,
                        data=None if f.rtr else f.data, is_fd=f.fd,
                        channel=f.iface if channel is None else channel)
            for f, t in zip(trace.frames, ts)]


def candump_line(msg: can.Message) -> str:
    """`candump -L` of one frame, as can-utils prints it (no direction suffix: canplayer, log2asc
    and cantools read it)."""
    cid = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    payload = "R" if msg.is_remote_frame else bytes(msg.data).hex().upper()
    if msg.is_fd:       # candump's FD form: ID##<flags nibble><data>
        payload = f"#{int(msg.bitrate_switch) | int(msg.error_state_indicator) << 1:X}{payload}"
    return f"({msg.timestamp:.6f}) {msg.channel} {cid}#{payload}"


def export(trace: Trace, out_dir: str | os.PathLike[str], bitrate: float = BITRATE) -> dict[str, Path]:
    """Write trace.asc and trace.blf (Vector, python-can's writers, channel 1, trace timestamps)
    and, for a lockstep trace, trace_sim.log (candump -L on the simulated clock, sim_time_stamps);
    all mode 0644. Returns {file name: path} of what was written."""
    out_dir = Path(out_dir)
    msgs = messages(trace, channel=0)     # python-can's writers number from 0: Vector channel 1
    written = {}
    for name, writer in (("trace.asc", can.ASCWriter), ("trace.blf", can.BLFWriter)):
        with writer(out_dir / name, channel=1) as w:
            for m in msgs:
                w.on_message_received(m)
        written[name] = out_dir / name
    if (sim_step_tags(trace) >= 0).any():
        path = out_dir / "trace_sim.log"
        path.write_text("".join(candump_line(m) + "\n" for m in
                                messages(trace, sim_time_stamps(trace, bitrate))))
        written["trace_sim.log"] = path
    for path in written.values():
        os.chmod(path, FILE_MODE)
    return written
