"""The only CAN codec of the project: every frame of dbc/suspension.dbc, encoded and decoded with
cantools from that file, with the E2E protection the DBC comments define.

E2E (AUTOSAR profile 1 style): byte 0 of a protected frame is a CRC-8/SAE-J1850 (poly 0x1D, init
0xFF, xorout 0xFF, not reflected) computed over the data ID low byte, the data ID high byte, then
payload bytes 1..DLC-1; the data ID is the frame ID. A 4-bit alive counter (signal `<prefix>_Counter`)
counts +1 mod 16 per frame. Protected frames are recognised from the DBC itself: an 8-bit signal
named `*_CRC` at bit 0. Frames without one (RIG_Tick) carry no E2E.

Speed (the HIL plant runs this every 1 ms step, ~50x slower under the TCG microVM): at
construction each message of the DBC gets a `_Packer` derived from its cantools Message/Signal
objects (start bit, length, byte order, signedness, scale, offset, min/max: nothing restated
here), which packs/unpacks with plain integer arithmetic. It takes only values that cantools'
strict encode would accept and produces the same bytes (tests/python/test_bus_fast.py proves it
for every message); anything else (a value out of range, an unknown or missing signal, a type
cantools treats specially) goes to cantools itself, so errors are raised exactly as before.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import can
import cantools
import numpy as np
from cantools.database.conversion import (BaseConversion, IdentityConversion, LinearConversion,
                                          LinearIntegerConversion, NamedSignalConversion)

from plant_sim.bus import flags
from plant_sim.dbcfile import load_dbc, sensor_signals
from plant_sim.physics.sensors import DBC_PATH, STRUT_SIGNALS, StrutMeasurement

CRC8_POLY = 0x1D
CRC8_INIT = 0xFF
CRC8_XOROUT = 0xFF
COUNTER_MODULO = 16  # 4-bit alive counters
TICK_MESSAGE, TICK_SIGNAL = "RIG_Tick", "TICK_Index"


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC8_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _crc_table()


def _crc_state(data_id: int) -> int:
    """CRC register after the data-ID bytes (low, high): the start state of _crc_from."""
    return _TABLE[_TABLE[CRC8_INIT ^ (data_id & 0xFF)] ^ ((data_id >> 8) & 0xFF)]


def _crc_from(state: int, data: bytes | bytearray, start: int) -> int:
    """crc8_j1850(data[start:], data_id) given state = _crc_state(data_id)."""
    table = _TABLE
    for i in range(start, len(data)):
        state = table[state ^ data[i]]
    return state ^ CRC8_XOROUT


def crc8_j1850(data: bytes, data_id: int | None = None) -> int:
    """CRC-8/SAE-J1850 of data; with data_id, of (id low byte, id high byte) + data (E2E P1 style).
    Check value: crc8_j1850(b"123456789") == 0x4B."""
    crc = CRC8_INIT
    if data_id is not None:
        data = bytes((data_id & 0xFF, (data_id >> 8) & 0xFF)) + bytes(data)
    for b in data:
        crc = _TABLE[crc ^ b]
    return crc ^ CRC8_XOROUT


class BusError(ValueError):
    """A frame failed decoding or its E2E check; the message says which check."""


_NUMERIC = (float, int, bool)
_FAULT_KEYS = frozenset(("chassis", "actuator"))  # encode_sensors' faults keys
# the two sensor frames and their self-diagnosis bits; which reading each carries is the DBC's
# (its SensorChannel attributes)
SENSOR_FRAMES = (("PLANT_Chassis", "CHS_SensorFault"), ("PLANT_Actuator", "ACT_SensorFault"))


class _Packer:
    """Fast encode/decode of one DBC message, derived from its cantools objects.

    `pack(values, strict)` returns the frame bytes cantools' `Message.encode(values, strict)` would
    return, or None when it cannot vouch for that (the caller then asks cantools, which raises
    or encodes). `unpack(data)` is `Message.decode(data, decode_choices=False)` for data of the
    message's length. Both are straight-line Python compiled at construction from the signal
    list (`.source` shows it); every constant in them comes from the cantools Signal objects.
    `build` returns None for messages it does not handle (multiplexed, container, float
    signals, conversions other than identity/linear): those always go to cantools."""

    __slots__ = ("name", "source", "pack", "unpack", "pack_fields")

    def __init__(self, name: str, source: str, pack: Callable[..., bytes | None],
                 unpack: Callable[[bytes], dict[str, Any]], pack_fields: Callable[..., bytes | None]) -> None:
        self.name, self.source, self.pack, self.unpack = name, source, pack, unpack
        self.pack_fields = pack_fields

    @classmethod
    def build(cls, m: cantools.database.can.Message) -> "_Packer | None":
        if m.is_container or m.is_multiplexed() or not m.signals:
            return None
        n_bits = 8 * m.length
        consts: dict[str, Any] = {"_NUMERIC": _NUMERIC}
        enc = [f"def pack(values, strict=True):",
               f"    if len(values) != {len(m.signals)}:",
               f"        return None",
               f"    try:"]
        # pack(values, strict=False) for numeric values given in signal order, without the dict,
        # the type and the range checks (the per-step sensor frames): the same arithmetic
        pos = [f"def pack_fields({', '.join(f'v{i}' for i in range(len(m.signals)))}):",
               f"    try:"]
        dec = [f"def unpack(data):",
               f"    le = int.from_bytes(data, 'little')",
               f"    be = int.from_bytes(data, 'big')"]
        fields, out = [], []
        for i, sig in enumerate(m.signals):
            conv = sig.conversion
            if conv.is_float:
                return None
            if isinstance(conv, NamedSignalConversion):
                # what NamedSignalConversion delegates numeric values to
                conv = BaseConversion.factory(scale=conv.scale, offset=conv.offset, is_float=False)
            if isinstance(conv, IdentityConversion):
                linear = False                # raw = round(v); decoded = raw
            elif isinstance(conv, (LinearConversion, LinearIntegerConversion)):
                # raw = round((v - offset) / scale); raw*scale+offset. LinearIntegerConversion
                # (integer scale and offset) divides exactly where divmod finds no remainder: the
                # same raw value, and int * int decodes to the int cantools returns
                linear = True
            else:
                return None                   # another conversion: leave to cantools
            if sig.byte_order == "little_endian":
                word, shift = "le", sig.start
            else:
                nb = 8 * (sig.start // 8) + (7 - sig.start % 8)   # network bit of the MSB
                word, shift = "be", n_bits - nb - sig.length
            if shift < 0 or shift + sig.length > n_bits:
                return None
            mask = (1 << sig.length) - 1
            if sig.is_signed:
                rmin, rmax = -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
            else:
                rmin, rmax = 0, mask
            tol = abs(sig.conversion.scale) * 1e-6    # cantools' strict-range tolerance
            consts[f"_off{i}"], consts[f"_sc{i}"] = conv.offset, conv.scale
            consts[f"_lo{i}"] = None if sig.minimum is None else sig.minimum - tol
            consts[f"_hi{i}"] = None if sig.maximum is None else sig.maximum + tol
            consts[f"_name{i}"] = sig.name
            v, r = f"v{i}", f"r{i}"
            enc.append(f"        {v} = values[_name{i}]")
            enc.append(f"        if type({v}) not in _NUMERIC:")
            enc.append(f"            return None")
            if sig.minimum is not None:
                enc.append(f"        if strict and not {v} >= _lo{i}:")   # also NaN: cantools raises
                enc.append(f"            return None")
            if sig.maximum is not None:
                enc.append(f"        if strict and not {v} <= _hi{i}:")
                enc.append(f"            return None")
            for lines in (enc, pos):
                lines.append(f"        {r} = round(({v} - _off{i}) / _sc{i})" if linear else
                             f"        {r} = round({v})")
                lines.append(f"        if {r} < {rmin} or {r} > {rmax}:")   # does not fit the field
                lines.append(f"            return None")
            fields.append((word, f"(({r} & {mask}) << {shift})"))
            dec.append(f"    {r} = ({word} >> {shift}) & {mask}")
            if sig.is_signed:
                dec.append(f"    if {r} > {rmax}:")
                dec.append(f"        {r} -= {1 << sig.length}")
            out.append(f"_name{i}: {r} * _sc{i} + _off{i}" if linear else f"_name{i}: {r}")
        enc.append(f"    except (KeyError, ValueError, OverflowError, TypeError):")
        enc.append(f"        return None                # missing signal, NaN, infinity: cantools raises")
        pos.append(f"    except (ValueError, OverflowError, TypeError):")
        pos.append(f"        return None                # NaN, infinity, not a number: cantools decides")
        le_expr = " | ".join(f for w, f in fields if w == "le") or "0"
        be_expr = " | ".join(f for w, f in fields if w == "be")
        for lines in (enc, pos):
            if be_expr:
                lines.append(f"    return (({be_expr}) | int.from_bytes(({le_expr}).to_bytes({m.length}, 'little'), "
                             f"'big')).to_bytes({m.length}, 'big')")
            else:
                lines.append(f"    return ({le_expr}).to_bytes({m.length}, 'little')")
        if not be_expr:
            dec.pop(2)                        # no Motorola signal: no big-endian word
        dec.append("    return {" + ", ".join(out) + "}")
        source = "\n".join(enc + [""] + pos + [""] + dec) + "\n"
        exec(compile(source, f"<packer {m.name}>", "exec"), consts)
        return cls(m.name, source, consts["pack"], consts["unpack"], consts["pack_fields"])


class Codec:
    def __init__(self, dbc_path: str | Path = DBC_PATH) -> None:
        self.db = load_dbc(dbc_path)
        self.flags = flags.load_flags(dbc_path)   # ECU_Status's fault word <-> its ST_Flt* signals
        self._crc_sig: dict[int, str | None] = {}
        self._ctr_sig: dict[int, str | None] = {}
        for m in self.db.messages:
            crc = [s.name for s in m.signals
                   if s.name.endswith("_CRC") and s.start == 0 and s.length == 8]
            ctr = [s.name for s in m.signals if s.name.endswith("_Counter")]
            self._crc_sig[m.frame_id] = crc[0] if crc else None
            self._ctr_sig[m.frame_id] = ctr[0] if ctr else None
        # per-step fast path (see the module docstring): lookups, packers, CRC start states
        self._by_name = {m.name: m for m in self.db.messages}
        self._by_id = {m.frame_id: m for m in self.db.messages if not m.is_extended_frame}
        self._packer: dict[int, _Packer | None] = {m.frame_id: _Packer.build(m)
                                                    for m in self.db.messages}
        self._crc_state = {fid: _crc_state(fid) for fid in self._by_id}
        self._tx = {}   # name -> what encode() needs, in one lookup
        for m in self.db.messages:
            p = self._packer[m.frame_id]
            self._tx[m.name] = (m, m.frame_id, self._crc_sig[m.frame_id], self._ctr_sig[m.frame_id],
                                None if p is None else p.pack, self._crc_state.get(m.frame_id))
        # per sensor frame: its name, fault signal, {signal: index of its reading in STRUT_SIGNALS}
        on_bus = {sig: STRUT_SIGNALS.index(ch) for _, sig, ch in sensor_signals(dbc_path)}
        self._sensor_layout = tuple(
            (name, fault, {sg.name: on_bus[sg.name] for sg in self._by_name[name].signals if sg.name in on_bus})
            for name, fault in SENSOR_FRAMES)
        self._sensor_tx = tuple(self._sensor_packer(name, fault, sigs)
                                for name, fault, sigs in self._sensor_layout)
        tick = self._tx[TICK_MESSAGE]
        tick_p = self._packer[tick[1]]
        # RIG_Tick positionally: its only signal is the index (no CRC, no counter), modulo its field
        self._tick_modulo = 1 << tick[0].get_signal_by_name(TICK_SIGNAL).length
        self._tick_tx = ((tick[1], tick_p.pack_fields)
                         if tick_p is not None and [s.name for s in tick[0].signals] == [TICK_SIGNAL]
                         else None)

    # ---------------------------------------------------------------- generic
    def is_protected(self, frame_id: int) -> bool:
        return self._crc_sig.get(frame_id) is not None

    def encode(self, name: str, signals: Mapping[str, Any], counter: int | None = None,
               strict: bool = True) -> can.Message:
        """Frame `name` from physical signal values; fills the alive counter and the CRC.
        Values outside a signal's minimum/maximum raise (cantools strict): nothing is clipped
        here. strict=False takes any value that fits the signal's field: a sensor sends what it
        reads, and the DBC's minimum/maximum is the receiver's plausibility range."""
        fid, data = self.encode_frame(name, signals, counter, strict)
        return can.Message(arbitration_id=fid, data=data, is_extended_id=False)

    def encode_frame(self, name: str, signals: Mapping[str, Any],
                     counter: int | None = None, strict: bool = True) -> tuple[int, bytes]:
        """encode() as (frame ID, payload bytes), without building a can.Message."""
        if name not in self._tx:
            self.db.get_message_by_name(name)   # raises KeyError as cantools does
        m, fid, crc_sig, ctr_sig, pack, crc_state = self._tx[name]
        values = dict(signals)
        if ctr_sig is not None:
            if counter is None:
                raise BusError(f"{name}: alive counter required")
            values[ctr_sig] = counter % COUNTER_MODULO
        if crc_sig is not None:
            values[crc_sig] = 0
        data = pack(values, strict) if pack is not None else None
        if data is None:     # not vouched for by the fast path: cantools encodes or raises
            data = m.encode(values, strict=strict)
        if crc_sig is not None:
            if crc_state is None:
                crc_state = _crc_state(fid)
            data = bytes((_crc_from(crc_state, data, 1),)) + data[1:]
        return fid, data

    def check(self, msg: can.Message, expect: str | None = None,
              expected_counter: int | None = None) -> list[str]:
        """Every E2E/format error of a received frame (empty list = valid)."""
        errors: list[str] = []
        m = self._by_id.get(msg.arbitration_id)
        if m is None:
            try:
                m = self.db.get_message_by_frame_id(msg.arbitration_id)
            except KeyError:
                return [f"unknown frame ID 0x{msg.arbitration_id:X}"]
        if expect is not None and m.name != expect:
            errors.append(f"expected {expect}, got {m.name}")
        if msg.is_extended_id:
            errors.append(f"{m.name}: extended ID")
        data = msg.data
        if len(data) != m.length:
            errors.append(f"{m.name}: DLC {len(data)} != {m.length}")
            return errors
        crc_sig = self._crc_sig[m.frame_id]
        if crc_sig is not None:
            state = self._crc_state.get(m.frame_id)
            want = (_crc_from(state, data, 1) if state is not None
                    else crc8_j1850(bytes(data[1:]), m.frame_id))
            if data[0] != want:
                errors.append(f"{m.name}: CRC 0x{data[0]:02X} != 0x{want:02X}")
        ctr_sig = self._ctr_sig[m.frame_id]
        if expected_counter is not None and ctr_sig is not None:
            got = self._decode_raw(m.frame_id, bytes(data))[ctr_sig]
            if got != expected_counter % COUNTER_MODULO:
                errors.append(f"{m.name}: alive counter {got} != {expected_counter % COUNTER_MODULO}")
        return errors

    def frame_ok(self, frame_id: int, data: bytes) -> bool:
        """`not check(msg)` for an 11-bit data frame of a DBC message (DLC, CRC), cheaper."""
        m = self._by_id.get(frame_id)
        if m is None:
            return not self.check(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        if len(data) != m.length:
            return False
        if self._crc_sig[frame_id] is not None:
            return data[0] == _crc_from(self._crc_state[frame_id], data, 1)
        return True

    def decode_frame(self, frame_id: int, data: bytes) -> dict[str, Any]:
        """decode(msg, verify=False) of the 11-bit data frame (frame_id, data)."""
        try:
            return self._decode_raw(frame_id, bytes(data))
        except (KeyError, ValueError, cantools.database.errors.DecodeError) as exc:
            raise BusError(f"frame 0x{frame_id:X}: {exc}") from None

    def decode(self, msg: can.Message, verify: bool = True) -> dict[str, Any]:
        """Physical signal values of a frame; with verify, raises BusError on any check() error."""
        if verify:
            errors = self.check(msg)
            if errors:
                raise BusError("; ".join(errors))
        try:
            return self._decode_raw(msg.arbitration_id, bytes(msg.data))
        except (KeyError, ValueError, cantools.database.errors.DecodeError) as exc:
            raise BusError(f"frame 0x{msg.arbitration_id:X}: {exc}") from None

    def _decode_raw(self, frame_id: int, data: bytes) -> dict[str, Any]:
        """db.decode_message(frame_id, data, decode_choices=False) as a dict, fast when it can."""
        m = self._by_id.get(frame_id)
        p = self._packer.get(frame_id) if m is not None else None
        if m is not None and p is not None and len(data) == m.length:
            return p.unpack(data)
        # a plain (not container) message: cantools returns its signal dict
        return dict(cast(Mapping[str, Any], self.db.decode_message(frame_id, data, decode_choices=False)))

    # ---------------------------------------------------------------- per message
    def _sensor_packer(self, name: str, fault: str,
                       signals: dict[str, int]) -> tuple[int, int, Callable[..., bytes | None], tuple[int, ...]] | None:
        """(frame ID, CRC start state, pack_fields, the readings' indices in signal order) of a
        sensor frame whose DBC signal order is CRC, counter, fault bit, then its sensor signals;
        else None (encode_sensor_frames then uses encode_frame)."""
        m, fid, crc_sig, ctr_sig, _, crc_state = self._tx[name]
        p = self._packer[fid]
        if p is None or crc_state is None or [sg.name for sg in m.signals] != [crc_sig, ctr_sig, fault, *signals]:
            return None
        return fid, crc_state, p.pack_fields, tuple(signals.values())

    def sensor_signals(self, readings: Sequence[float], fault: bool, frame: int) -> dict[str, Any]:
        """The signal dict of sensor frame `frame` (0 PLANT_Chassis, 1 PLANT_Actuator) for the five
        readings (STRUT_SIGNALS order, SI)."""
        _, fault_sig, sigs = self._sensor_layout[frame]
        return {fault_sig: int(fault), **{sig: readings[i] for sig, i in sigs.items()}}

    # The sensor frames carry any reading that fits the field (strict=False): the ECU, not the
    # sender, rejects one beyond the plausibility range (the DBC's minimum/maximum).
    def encode_sensors(self, meas: StrutMeasurement, counter: int,
                       faults: Mapping[str, bool] | None = None) -> list[can.Message]:
        """[PLANT_Chassis, PLANT_Actuator] of one sample of the strut's sensors, both with alive
        counter `counter`. faults: optional {"chassis": bool, "actuator": bool} sensor
        self-diagnosis bits."""
        faults = faults or {}
        if not faults.keys() <= _FAULT_KEYS:
            raise BusError(f"unknown fault keys {sorted(set(faults) - _FAULT_KEYS)}")
        readings = meas.readings
        return [self.encode(name, self.sensor_signals(readings, bool(faults.get(key, False)), i),
                            counter, strict=False)
                for i, ((name, _), key) in enumerate(zip(SENSOR_FRAMES, ("chassis", "actuator")))]

    def encode_sensor_frames(self, values: Sequence[float], counter: int, chassis_fault: bool = False,
                             actuator_fault: bool = False) -> list[tuple[int, bytes]]:
        """encode_sensors as [(ID, bytes), (ID, bytes)] from the five readings (STRUT_SIGNALS
        order, floats; StrutSensors.measure_values): the same frames, no dataclass or
        can.Message. The per-step path: each frame is packed positionally (_Packer.pack_fields,
        the arithmetic of encode_frame(strict=False)); a value it cannot vouch for goes through
        encode_frame."""
        out = []
        c = counter % COUNTER_MODULO
        for i, fault in enumerate((chassis_fault, actuator_fault)):
            tx = self._sensor_tx[i]
            if tx is not None:
                fid, crc_state, pack, idx = tx
                data = pack(0, c, 1 if fault else 0, *[values[j] for j in idx])
                if data is not None:
                    out.append((fid, bytes((_crc_from(crc_state, data, 1),)) + data[1:]))
                    continue
            out.append(self.encode_frame(SENSOR_FRAMES[i][0], self.sensor_signals(values, fault, i),
                                         counter, strict=False))
        return out

    def encode_valve_cmd(self, voltage: float, force_ref: float, counter: int,
                         sensor_counter: int, strut_active: bool = False) -> can.Message:
        """strut_active: CMD_StrutActive, True = bypass solenoid energised (bypass closed, active
        strut); the default False is the safe state (bypass open, passive path)."""
        return self.encode("ECU_ValveCmd", {"CMD_Voltage": voltage, "CMD_ForceRef": force_ref,
                                            "CMD_SensorCounter": sensor_counter % COUNTER_MODULO,
                                            "CMD_StrutActive": int(bool(strut_active))},
                           counter)

    def encode_status(self, counter: int, state: int, fault_flags: int = 0, reject_count: int = 0,
                      fault_count: int = 0, loop_mode: int = 0, rx_overflow: bool = False,
                      can_error_passive: bool = False, bus_off_count: int = 0, sens_mon: int = 0) -> can.Message:
        """fault_flags: the ECU's fault word (plant_sim.bus.flags.FLAG masks), sent as the
        ST_Flt* signals; sens_mon: ST_SensMon (the sensor monitor's reason, 0 = none)."""
        return self.encode("ECU_Status", {
            **flags.signals(fault_flags, self.flags), "ST_State": state, "ST_SensMon": sens_mon,
            "ST_RejectCount": reject_count,
            "ST_FaultCount": fault_count, "ST_LoopMode": loop_mode,
            "ST_RxOverflow": int(rx_overflow), "ST_CanErrorPassive": int(can_error_passive),
            "ST_BusOffCount": bus_off_count}, counter)

    def encode_tick(self, index: int) -> can.Message:
        return self.encode(TICK_MESSAGE, {TICK_SIGNAL: index % self._tick_modulo})

    def encode_tick_frame(self, index: int) -> tuple[int, bytes]:
        """encode_tick as (ID, bytes), packed positionally (the lockstep node's per-step path)."""
        if self._tick_tx is not None:
            data = self._tick_tx[1](index % self._tick_modulo)
            if data is not None:
                return self._tick_tx[0], data
        return self.encode_frame(TICK_MESSAGE, {TICK_SIGNAL: index % self._tick_modulo})

    def check_chassis(self, msg: can.Message, expected_counter: int | None = None) -> list[str]:
        return self.check(msg, "PLANT_Chassis", expected_counter)

    def check_actuator(self, msg: can.Message, expected_counter: int | None = None) -> list[str]:
        return self.check(msg, "PLANT_Actuator", expected_counter)

    def check_valve_cmd(self, msg: can.Message, expected_counter: int | None = None) -> list[str]:
        return self.check(msg, "ECU_ValveCmd", expected_counter)

    def check_status(self, msg: can.Message, expected_counter: int | None = None) -> list[str]:
        return self.check(msg, "ECU_Status", expected_counter)

    def check_tick(self, msg: can.Message) -> list[str]:
        return self.check(msg, "RIG_Tick")

    def readings(self, chassis: can.Message, actuator: can.Message) -> list[float]:
        """Inverse of encode_sensors (verifies both frames): the five readings, STRUT_SIGNALS order."""
        out = [0.0] * len(STRUT_SIGNALS)
        for (_, _, sigs), msg in zip(self._sensor_layout, (chassis, actuator)):
            d = self.decode(msg)
            for sig, i in sigs.items():
                out[i] = float(d[sig])
        return out


class AliveCounter:
    """Receiver-side alive-counter supervision: `.update(counter)` returns the number of frames
    lost since the previous one (0 = in sequence; a repeat counts as -1, i.e. stale)."""

    def __init__(self) -> None:
        self.last: int | None = None

    def update(self, counter: int) -> int:
        if self.last is None:
            self.last = counter
            return 0
        gap = (counter - self.last) % COUNTER_MODULO
        self.last = counter
        return -1 if gap == 0 else gap - 1
