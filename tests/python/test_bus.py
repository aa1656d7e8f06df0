"""CAN codec: CRC-8/SAE-J1850 known answers, E2E data-ID folding, frame layouts, round trips and
error detection for every message of dbc/suspension.dbc."""
import re

import can
import cantools
import numpy as np
import pytest
from crccheck.crc import Crc8SaeJ1850  # independent implementation for cross-checks

from plant_sim.bus.codec import AliveCounter, BusError, Codec, crc8_j1850
from plant_sim.bus.flags import FLAG
from plant_sim.physics.sensors import StrutMeasurement


def _strut(body: float, wheel: float, travel: float, p_a: float, p_b: float) -> StrutMeasurement:
    """Readings in SI (force unused by the codec)."""
    return StrutMeasurement(body, wheel, travel, 0.0, p_a, p_b)


@pytest.fixture(scope="module")
def codec():
    return Codec()


def _bitwise_crc(data: bytes) -> int:
    """Textbook bit-serial CRC-8: poly 0x1D, init 0xFF, xorout 0xFF, MSB first."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


# AUTOSAR SWS CRC library, CRC8 (SAE J1850) check values.
@pytest.mark.parametrize("data, crc", [
    ("313233343536373839", 0x4B),  # "123456789", the catalogue check value
    ("00000000", 0x59), ("F20183", 0x37), ("0FAA0055", 0x79), ("00FF5511", 0xB8),
    ("332255AABBCCDDEEFF", 0xCB), ("926B55", 0x8C), ("FFFFFFFF", 0x74),
])
def test_crc8_known_answers(data, crc):
    b = bytes.fromhex(data)
    assert crc8_j1850(b) == crc == _bitwise_crc(b) == Crc8SaeJ1850.calc(b)


def test_data_id_folded_low_byte_first():
    payload = bytes.fromhex("93D2049CFF")
    assert crc8_j1850(payload, 0x0080) == _bitwise_crc(bytes([0x80, 0x00]) + payload)
    assert crc8_j1850(payload, 0x0102) == _bitwise_crc(bytes([0x02, 0x01]) + payload)
    assert crc8_j1850(payload, 0x0101) != crc8_j1850(payload, 0x0102)


def test_data_id_is_frame_id_as_documented(codec):
    """Each protected frame's DBC comment names its data ID: it equals the frame ID."""
    protected = [m for m in codec.db.messages if codec.is_protected(m.frame_id)]
    assert {m.name for m in protected} == {"ECU_ValveCmd", "PLANT_Chassis", "PLANT_Actuator",
                                           "ECU_Status"}
    for m in protected:
        ids = re.findall(r"data ID 0x([0-9A-Fa-f]+)", m.comment)
        assert ids and int(ids[0], 16) == m.frame_id, m.name
    assert not codec.is_protected(codec.db.get_message_by_name("RIG_Tick").frame_id)


def test_valve_cmd_known_frame(codec):
    """Layout by hand from the DBC: byte1 = counter | sensor_counter << 4, voltage int16 LE at
    1 mV, force int16 LE at 1 N, byte 6 bit 0 = CMD_StrutActive (bits 1..7 reserved, 0),
    byte0 = CRC over (0x80, 0x00, bytes 1..6)."""
    for strut, byte6 in ((False, 0x00), (True, 0x01)):
        msg = codec.encode_valve_cmd(1.234, -100.0, counter=3, sensor_counter=9, strut_active=strut)
        body = bytes([0x93, 0xD2, 0x04, 0x9C, 0xFF, byte6])
        want = bytes([Crc8SaeJ1850.calc(bytes([0x80, 0x00]) + body)]) + body
        assert msg.arbitration_id == 0x80 and not msg.is_extended_id and bytes(msg.data) == want
        assert isinstance(msg, can.Message)
    # the default is the safe state: bypass open (passive path)
    assert codec.decode(codec.encode_valve_cmd(0.0, 0.0, 0, 0))["CMD_StrutActive"] == 0


def test_strut_active_value_table(codec):
    """CMD_StrutActive's VAL_ names say which way the solenoid is: 1 energised (bypass closed)."""
    sig = codec.db.get_message_by_name("ECU_ValveCmd").get_signal_by_name("CMD_StrutActive")
    assert (sig.start, sig.length, sig.is_signed) == (48, 1, False)
    assert {int(k): str(v) for k, v in sig.choices.items()} == {0: "BYPASS_OPEN_PASSIVE",
                                                                 1: "BYPASS_CLOSED_ACTIVE"}


def test_sensor_known_frames(codec):
    """The readings go on the bus in the parts' counts (scale = LSB), little endian, CRC'd."""
    chs, act = codec.encode_sensors(_strut(1234 * 0.00363, -500 * 0.239, 1000 * 6.1e-5, 1229 * 8545.0,
                                           1000 * 8545.0), counter=17, faults={"chassis": True})  # counter mod 16
    body = bytes([0x01 | 0x10, *(1234).to_bytes(2, "little", signed=True),
                  *(-500).to_bytes(2, "little", signed=True),
                  *(1000).to_bytes(2, "little", signed=True)])
    want = bytes([Crc8SaeJ1850.calc(bytes([0x01, 0x01]) + body)]) + body
    assert chs.arbitration_id == 0x101 and bytes(chs.data) == want
    body = bytes([0x01, *(1229).to_bytes(2, "little"), *(1000).to_bytes(2, "little")])
    want = bytes([Crc8SaeJ1850.calc(bytes([0x02, 0x01]) + body)]) + body
    assert act.arbitration_id == 0x102 and bytes(act.data) == want


def test_the_bus_carries_no_state(codec):
    """No frame the ECU reads carries a state a car cannot measure: its PLANT frames hold the
    CRC, counter, fault bit and the DBC's SensorChannel signals only."""
    for name in ("PLANT_Chassis", "PLANT_Actuator"):
        m = codec.db.get_message_by_name(name)
        rest = [s.name for s in m.signals if not s.name.endswith(("_CRC", "_Counter", "_SensorFault"))]
        assert rest and all(s.dbc.attributes["SensorChannel"].value
                            for s in m.signals if s.name in rest)


def test_round_trip_every_message(codec):
    meas = _strut(-12 * 0.00363, 77 * 0.239, -321 * 6.1e-5, 2000 * 8545.0, 4096 * 8545.0)
    chs, act = codec.encode_sensors(meas, 7, faults={"actuator": True})
    back = codec.readings(chs, act)
    np.testing.assert_allclose(back, meas.readings, rtol=1e-12)
    assert codec.decode(act)["ACT_SensorFault"] == 1 and codec.decode(chs)["CHS_SensorFault"] == 0
    d = codec.decode(codec.encode_valve_cmd(-9.999, 1234.0, 15, 2, strut_active=True))
    assert (d["CMD_Voltage"], d["CMD_ForceRef"], d["CMD_Counter"], d["CMD_SensorCounter"],
            d["CMD_StrutActive"]) == (pytest.approx(-9.999), 1234, 15, 2, 1)
    frame = codec.encode_status(4, state=2, fault_flags=0x4000A5 | FLAG["AUTH"], reject_count=255, fault_count=3,
                                loop_mode=1, rx_overflow=True, can_error_passive=False,
                                bus_off_count=7, sens_mon=2)
    st = codec.decode(frame)
    got_flags = {k: v for k, v in st.items() if k.startswith("ST_Flt")}
    assert {k for k, v in got_flags.items() if v} == {"ST_FltChsTimeout", "ST_FltDlc",
                                                      "ST_FltCounterGap", "ST_FltChsSensor",
                                                      "ST_FltSeqConflict", "ST_FltAuth"}
    assert len(got_flags) == len(FLAG)                     # every flag of the DBC, one signal each
    assert bytes(frame.data[2:5]) == b"\xa5\x00\x40"   # the fault word's bytes, little endian
    assert frame.data[7] & 0xF0 == 0x80 | (7 << 4)     # ST_FltAuth in bit 63 above ST_BusOffCount
    assert {k: v for k, v in st.items() if not k.startswith("ST_Flt")} == {
        "ST_CRC": st["ST_CRC"], "ST_Counter": 4, "ST_State": 2, "ST_SensMon": 2,
        "ST_RejectCount": 255, "ST_FaultCount": 3, "ST_LoopMode": 1,
        "ST_RxOverflow": 1, "ST_CanErrorPassive": 0, "ST_BusOffCount": 7}
    assert codec.decode(codec.encode_tick(65537)) == {"TICK_Index": 1}


def test_every_single_bit_flip_detected(codec):
    frames = [codec.encode_valve_cmd(2.5, 300.0, 1, 1), codec.encode_status(2, 1),
              *codec.encode_sensors(_strut(0.5, -20.0, 0.01, 1.1e7, 1.0e7), 5)]
    for msg in frames:
        assert codec.check(msg) == []
        for byte in range(len(msg.data)):
            for bit in range(8):
                bad = bytearray(msg.data)
                bad[byte] ^= 1 << bit
                m2 = can.Message(arbitration_id=msg.arbitration_id, data=bytes(bad),
                                 is_extended_id=False)
                errs = codec.check(m2)
                assert errs and "CRC" in errs[0]
                with pytest.raises(BusError, match="CRC"):
                    codec.decode(m2)


def test_frame_under_wrong_id_fails(codec):
    """The data ID in the CRC catches a payload delivered under another protected ID."""
    chs = codec.encode_sensors(_strut(0.5, -20.0, 0.01, 1.1e7, 1.0e7), 3)[0]
    moved = can.Message(arbitration_id=0x300, data=chs.data, is_extended_id=False)  # both 8 bytes
    assert codec.check(moved) and all("CRC" in e for e in codec.check(moved))


def test_check_reports_dlc_unknown_counter_and_type(codec):
    msg = codec.encode_valve_cmd(0.0, 0.0, 5, 0)
    short = can.Message(arbitration_id=0x80, data=msg.data[:4], is_extended_id=False)
    assert codec.check_valve_cmd(short) == ["ECU_ValveCmd: DLC 4 != 7"]
    assert codec.check(can.Message(arbitration_id=0x123, data=b"\0")) == ["unknown frame ID 0x123"]
    assert codec.check_valve_cmd(msg, expected_counter=6) == ["ECU_ValveCmd: alive counter 5 != 6"]
    assert codec.check_valve_cmd(msg, expected_counter=21) == []  # compared mod 16
    assert codec.check_status(msg) == ["expected ECU_Status, got ECU_ValveCmd"]
    with pytest.raises(BusError, match="DLC"):
        codec.decode(short)
    with pytest.raises(BusError):  # even unverified, a short frame cannot be decoded
        codec.decode(short, verify=False)


def test_encode_refuses_out_of_range(codec):
    with pytest.raises(cantools.database.errors.EncodeError):
        codec.encode_valve_cmd(12.0, 0.0, 0, 0)  # beyond the +/-10 V signal range
    with pytest.raises(BusError):
        codec.encode_sensors(_strut(0.0, 0.0, 0.0, 0.0, 0.0), 0, faults={"wheel": True})


def test_alive_counter_supervision():
    ac = AliveCounter()
    assert [ac.update(c) for c in (14, 15, 0, 1, 4, 4, 5)] == [0, 0, 0, 0, 2, -1, 0]
