"""The codec's fast path (plant_sim.bus.codec._Packer) against cantools itself, for every message of
dbc/suspension.dbc and of a synthetic DBC with the layouts that one lacks (Motorola byte order,
offsets, odd bit lengths, value tables): for random, grid, rounding-tie, edge and out-of-range
signal values the fast path gives byte-identical frames to cantools' strict encode or declines
(returns None, so cantools raises exactly as before); it decodes every payload as cantools does."""
import math

import can
import cantools
import numpy as np
import pytest

from plant_sim.bus.codec import Codec, _Packer, crc8_j1850
from plant_sim.physics.sensors import DBC_PATH, STRUT_SIGNALS

SYNTH_DBC = '''VERSION ""
BS_:
BU_: A B
BO_ 291 SYNTH_Mixed: 8 A
 SG_ M_BeSigned : 7|12@0- (0.05,-3) [-105|99] "" B
 SG_ M_BeUnsigned : 11|9@0+ (1,0) [0|511] "" B
 SG_ M_LeOffset : 24|13@1+ (0.25,100) [100|2147.75] "" B
 SG_ M_LeSigned : 37|7@1- (2.5,1.5) [-158.5|158.5] "" B
 SG_ M_Choice : 44|3@1+ (1,0) [0|5] "" B
 SG_ M_BeWide : 55|16@0- (0.001,0) [-32.768|32.767] "" B
BO_ 1110 SYNTH_NoRange: 3 A
 SG_ N_Free : 0|20@1- (0.5,0) [0|0] "" B
 SG_ N_Bit : 23|1@0+ (1,0) [0|1] "" B
VAL_ 291 M_Choice 0 "OFF" 1 "ON" 7 "SNA" ;
'''


def _dbs():
    return [("suspension", cantools.database.load_file(str(DBC_PATH))),
            ("synthetic", cantools.database.load_string(SYNTH_DBC, database_format="dbc"))]


def _candidates(sig, rng):
    """Physical values for one signal: grid, ties, random, edges and beyond."""
    scale, offset = sig.conversion.scale, sig.conversion.offset
    length, signed = sig.length, sig.is_signed
    rmin = -(1 << (length - 1)) if signed else 0
    rmax = (1 << (length - 1)) - 1 if signed else (1 << length) - 1
    raws = [rmin, rmax, 0, 1, -1, rmin + 1, rmax - 1, *rng.integers(rmin, rmax + 1, 12).tolist()]
    vals = []
    for r in raws:
        vals.append(r * scale + offset)               # on the grid
        vals.append((r + 0.5) * scale + offset)       # rounding tie (half to even)
        vals.append((r - 0.5) * scale + offset)
        vals.append((r + 0.4999) * scale + offset)
    lo = sig.minimum if sig.minimum is not None else rmin * scale + offset
    hi = sig.maximum if sig.maximum is not None else rmax * scale + offset
    tol = abs(scale) * 1e-6
    vals += [lo, hi, lo - tol / 2, hi + tol / 2, lo - 2 * tol, hi + 2 * tol, lo - scale, hi + scale,
             *rng.uniform(lo, hi, 12).tolist(), (lo + hi) / 2, -0.0,
             (rmax + 1) * scale + offset, (rmin - 1) * scale + offset]
    if scale == 1 and offset == 0:
        vals += [int(r) for r in raws] + [True, False, rmax + 1, rmin - 1]
    vals += [math.nan, math.inf, -math.inf]
    return vals


def _cantools_encode(m, values):
    try:
        return m.encode(values, strict=True)
    except Exception as exc:  # noqa: BLE001 - any refusal counts as a refusal
        return exc


@pytest.mark.parametrize("which", ["suspension", "synthetic"])
def test_fast_pack_equals_cantools_strict_encode(which):
    rng = np.random.default_rng(2024)
    db = dict(_dbs())[which]
    n_fast = n_refused = 0
    for m in db.messages:
        p = _Packer.build(m)
        assert p is not None, m.name   # every message of these DBCs takes the fast path
        cands = {s.name: _candidates(s, rng) for s in m.signals}
        base = {s.name: (s.minimum if s.minimum is not None else 0) for s in m.signals}
        trials = []
        for s in m.signals:                       # each candidate of each signal, others at minimum
            for v in cands[s.name]:
                trials.append({**base, s.name: v})
        for _ in range(3000):                     # random combinations of candidates
            trials.append({s.name: cands[s.name][rng.integers(len(cands[s.name]))] for s in m.signals})
        for values in trials:
            want = _cantools_encode(m, dict(values))
            got = p.pack(values)
            if isinstance(want, Exception):
                assert got is None, (m.name, values, want)
                n_refused += 1
            elif got is not None:
                assert got == want, (m.name, values, got.hex(), want.hex())
                n_fast += 1
        # wrong signal sets: declined, as cantools refuses them
        some = dict(base)
        some.pop(m.signals[0].name)
        assert p.pack(some) is None and isinstance(_cantools_encode(m, some), Exception)
        assert p.pack({**base, "NoSuchSignal": 0}) is None
        assert p.pack({**base, m.signals[-1].name: np.float64(1.0)}) is None  # numpy: cantools'
    assert n_fast > 1000 and n_refused > 100


@pytest.mark.parametrize("which", ["suspension", "synthetic"])
def test_fast_unpack_equals_cantools_decode(which):
    rng = np.random.default_rng(7)
    db = dict(_dbs())[which]
    for m in db.messages:
        p = _Packer.build(m)
        payloads = [bytes(m.length), b"\xff" * m.length, b"\x80" * m.length, b"\x7f" * m.length]
        payloads += [bytes(rng.integers(0, 256, m.length, dtype=np.uint8)) for _ in range(3000)]
        for byte in range(m.length):
            for bit in range(8):
                d = bytearray(m.length)
                d[byte] = 1 << bit
                payloads.append(bytes(d))
        for data in payloads:
            want = db.decode_message(m.frame_id, data, decode_choices=False)
            got = p.unpack(data)
            assert list(got.items()) == list(want.items()), (m.name, data.hex())
            assert [type(v) for v in got.values()] == [type(v) for v in want.values()]


def _reference_encode(codec, name, signals, counter=None):
    """Codec.encode as it was before the fast path: cantools strict encode, then the CRC."""
    m = codec.db.get_message_by_name(name)
    values = dict(signals)
    crc_sig, ctr_sig = codec._crc_sig[m.frame_id], codec._ctr_sig[m.frame_id]
    if ctr_sig is not None:
        values[ctr_sig] = counter % 16
    if crc_sig is not None:
        values[crc_sig] = 0
    data = bytearray(m.encode(values, strict=True))
    if crc_sig is not None:
        data[0] = crc8_j1850(bytes(data[1:]), m.frame_id)
    return bytes(data)


def test_codec_frames_equal_reference_for_every_message():
    """Whole frames (CRC and counter included) and decoded values through the public API."""
    codec = Codec()
    rng = np.random.default_rng(11)
    for m in codec.db.messages:
        user = [s for s in m.signals if s.name != codec._crc_sig[m.frame_id]
                and s.name != codec._ctr_sig[m.frame_id]]
        for k in range(2000):
            values = {}
            for s in user:
                lo, hi = s.minimum, s.maximum
                if s.conversion.scale == 1 and rng.random() < 0.5:
                    values[s.name] = int(rng.integers(lo, hi + 1))
                else:
                    values[s.name] = float(rng.uniform(lo - 0.02 * (hi - lo), hi + 0.02 * (hi - lo)))
            counter = k if codec._ctr_sig[m.frame_id] else None
            try:
                want = _reference_encode(codec, m.name, values, counter)
            except Exception as exc:  # noqa: BLE001
                with pytest.raises(type(exc)):
                    codec.encode(m.name, values, counter)
                continue
            msg = codec.encode(m.name, values, counter)
            assert bytes(msg.data) == want and msg.arbitration_id == m.frame_id
            assert not msg.is_extended_id and codec.check(msg) == []
            assert codec.decode(msg) == dict(codec.db.decode_message(m.frame_id, want,
                                                                     decode_choices=False))


def test_out_of_range_still_refused_with_cantools_error():
    codec = Codec()
    with pytest.raises(cantools.database.errors.EncodeError, match="CMD_Voltage"):
        codec.encode_valve_cmd(10.0011, 0.0, 0, 0)
    # a sensor frame takes a reading beyond the plausibility range (the DBC's minimum/maximum,
    # body accel +/-29.4 m/s^2) as cantools' non-strict encode does, but never one beyond the
    # field (+/-118.9 m/s^2)
    m = codec.db.get_message_by_name("PLANT_Chassis")
    beyond = {"CHS_CRC": 0, "CHS_Counter": 3, "CHS_SensorFault": 0, "CHS_BodyAccel": 50.0,
              "CHS_WheelAccel": -600.0, "CHS_Travel": 0.0}
    got = codec.encode_sensor_frames([50.0, -600.0] + [0.0] * (len(STRUT_SIGNALS) - 2), 3)[0]
    assert got[1][1:] == m.encode(beyond, strict=False)[1:]
    with pytest.raises(cantools.database.errors.EncodeError, match="CHS_BodyAccel"):
        codec.encode("PLANT_Chassis", {k: v for k, v in beyond.items() if k != "CHS_CRC"}, counter=3)
    with pytest.raises(OverflowError, match="out of range"):
        codec.encode_sensor_frames([-119.0] + [0.0] * (len(STRUT_SIGNALS) - 1), 0)
    with pytest.raises(ValueError):
        codec.encode_sensor_frames([math.nan] + [0.0] * (len(STRUT_SIGNALS) - 1), 0)
    # long frames decode as cantools does (excess ignored) when not verified; DLC error when verified
    msg = codec.encode_tick(5)
    long = can.Message(arbitration_id=msg.arbitration_id, data=bytes(msg.data) + b"\0",
                       is_extended_id=False)
    assert codec.decode(long, verify=False) == {"TICK_Index": 5}
