"""The only CAN codec of the project: every frame of dbc/suspension.dbc, encoded and decoded with
cantools from that file, with the E2E protection the DBC comments define.

E2E (AUTOSAR profile 1 style): byte 0 of a protected frame is a CRC-8/SAE-J1850 (poly 0x1D, init
0xFF, xorout 0xFF, not reflected) computed over the data ID low byte, the data ID high byte, then
payload bytes 1..DLC-1; the data ID is the frame ID. A 4-bit alive counter (signal `<prefix>_Counter`)
counts +1 mod 16 per frame. Protected frames are recognised from the DBC itself: an 8-bit signal
named `*_CRC` at bit 0. Frames without one (RIG_Tick) carry no E2E.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import can
import cantools

from .sensors import DBC_PATH, Measurement

CRC8_POLY = 0x1D
CRC8_INIT = 0xFF
CRC8_XOROUT = 0xFF
COUNTER_MODULO = 16  # 4-bit alive counters


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC8_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _crc_table()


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


# Short names used by the encode_*/check_* helpers.
MESSAGES = {
    "valve_cmd": "ECU_ValveCmd",
    "chassis": "PLANT_Chassis",
    "actuator": "PLANT_Actuator",
    "status": "ECU_Status",
    "tick": "RIG_Tick",
}


class Codec:
    def __init__(self, dbc_path: str | Path = DBC_PATH) -> None:
        self.db = cantools.database.load_file(str(dbc_path))
        self._crc_sig: dict[int, str | None] = {}
        self._ctr_sig: dict[int, str | None] = {}
        for m in self.db.messages:
            crc = [s.name for s in m.signals
                   if s.name.endswith("_CRC") and s.start == 0 and s.length == 8]
            ctr = [s.name for s in m.signals if s.name.endswith("_Counter")]
            self._crc_sig[m.frame_id] = crc[0] if crc else None
            self._ctr_sig[m.frame_id] = ctr[0] if ctr else None

    # ---------------------------------------------------------------- generic
    def is_protected(self, frame_id: int) -> bool:
        return self._crc_sig.get(frame_id) is not None

    def encode(self, name: str, signals: Mapping[str, Any], counter: int | None = None) -> can.Message:
        """Frame `name` from physical signal values; fills the alive counter and the CRC.
        Values outside a signal's range raise (cantools strict): nothing is clipped here."""
        m = self.db.get_message_by_name(name)
        values = dict(signals)
        crc_sig, ctr_sig = self._crc_sig[m.frame_id], self._ctr_sig[m.frame_id]
        if ctr_sig is not None:
            if counter is None:
                raise BusError(f"{name}: alive counter required")
            values[ctr_sig] = counter % COUNTER_MODULO
        if crc_sig is not None:
            values[crc_sig] = 0
        data = bytearray(m.encode(values, strict=True))
        if crc_sig is not None:
            data[0] = crc8_j1850(bytes(data[1:]), m.frame_id)
        return can.Message(arbitration_id=m.frame_id, data=bytes(data), is_extended_id=False)

    def check(self, msg: can.Message, expect: str | None = None,
              expected_counter: int | None = None) -> list[str]:
        """Every E2E/format error of a received frame (empty list = valid)."""
        errors: list[str] = []
        try:
            m = self.db.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            return [f"unknown frame ID 0x{msg.arbitration_id:X}"]
        if expect is not None and m.name != expect:
            errors.append(f"expected {expect}, got {m.name}")
        if msg.is_extended_id:
            errors.append(f"{m.name}: extended ID")
        if len(msg.data) != m.length:
            errors.append(f"{m.name}: DLC {len(msg.data)} != {m.length}")
            return errors
        crc_sig = self._crc_sig[m.frame_id]
        if crc_sig is not None:
            want = crc8_j1850(bytes(msg.data[1:]), m.frame_id)
            if msg.data[0] != want:
                errors.append(f"{m.name}: CRC 0x{msg.data[0]:02X} != 0x{want:02X}")
        if expected_counter is not None and self._ctr_sig[m.frame_id] is not None:
            got = self.db.decode_message(m.frame_id, bytes(msg.data), decode_choices=False)[
                self._ctr_sig[m.frame_id]]
            if got != expected_counter % COUNTER_MODULO:
                errors.append(f"{m.name}: alive counter {got} != {expected_counter % COUNTER_MODULO}")
        return errors

    def decode(self, msg: can.Message, verify: bool = True) -> dict[str, Any]:
        """Physical signal values of a frame; with verify, raises BusError on any check() error."""
        if verify:
            errors = self.check(msg)
            if errors:
                raise BusError("; ".join(errors))
        try:
            return dict(self.db.decode_message(msg.arbitration_id, bytes(msg.data),
                                               decode_choices=False))
        except (KeyError, ValueError, cantools.database.errors.DecodeError) as exc:
            raise BusError(f"frame 0x{msg.arbitration_id:X}: {exc}") from None

    # ---------------------------------------------------------------- per message
    def encode_chassis(self, x1: float, x2: float, x3: float, counter: int,
                       fault: bool = False) -> can.Message:
        return self.encode("PLANT_Chassis", {"CHS_SensorFault": int(fault), "CHS_SuspDefl": x1,
                                             "CHS_BodyVel": x2, "CHS_TireDefl": x3}, counter)

    def encode_actuator(self, x4: float, force: float, counter: int,
                        fault: bool = False) -> can.Message:
        return self.encode("PLANT_Actuator", {"ACT_SensorFault": int(fault), "ACT_WheelVel": x4,
                                              "ACT_Force": force}, counter)

    def encode_sensors(self, meas: Measurement, counter: int,
                       faults: Mapping[str, bool] | None = None) -> list[can.Message]:
        """[PLANT_Chassis, PLANT_Actuator] of one sample, both with alive counter `counter`.
        faults: optional {"chassis": bool, "actuator": bool} sensor self-diagnosis bits."""
        faults = faults or {}
        unknown = set(faults) - {"chassis", "actuator"}
        if unknown:
            raise BusError(f"unknown fault keys {sorted(unknown)}")
        x = meas.x
        return [
            self.encode_chassis(float(x[0]), float(x[1]), float(x[2]), counter,
                                bool(faults.get("chassis", False))),
            self.encode_actuator(float(x[3]), float(meas.force), counter,
                                 bool(faults.get("actuator", False))),
        ]

    def encode_valve_cmd(self, voltage: float, force_ref: float, counter: int,
                         sensor_counter: int) -> can.Message:
        return self.encode("ECU_ValveCmd", {"CMD_Voltage": voltage, "CMD_ForceRef": force_ref,
                                            "CMD_SensorCounter": sensor_counter % COUNTER_MODULO},
                           counter)

    def encode_status(self, counter: int, state: int, fault_flags: int = 0, reject_count: int = 0,
                      fault_count: int = 0, loop_mode: int = 0, rx_overflow: bool = False,
                      can_error_passive: bool = False, bus_off_count: int = 0) -> can.Message:
        return self.encode("ECU_Status", {
            "ST_State": state, "ST_FaultFlags": fault_flags, "ST_RejectCount": reject_count,
            "ST_FaultCount": fault_count, "ST_LoopMode": loop_mode,
            "ST_RxOverflow": int(rx_overflow), "ST_CanErrorPassive": int(can_error_passive),
            "ST_BusOffCount": bus_off_count}, counter)

    def encode_tick(self, index: int) -> can.Message:
        return self.encode("RIG_Tick", {"TICK_Index": index % (1 << 16)})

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

    def measurement(self, chassis: can.Message, actuator: can.Message) -> Measurement:
        """Inverse of encode_sensors (verifies both frames)."""
        import numpy as np

        c, a = self.decode(chassis), self.decode(actuator)
        return Measurement(
            x=np.array([c["CHS_SuspDefl"], c["CHS_BodyVel"], c["CHS_TireDefl"], a["ACT_WheelVel"]]),
            force=float(a["ACT_Force"]),
        )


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
