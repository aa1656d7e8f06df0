"""The HIL node's hot path (plant_sim.hil.node: frames on python-can's socket, codec frames without
can.Message, block-drawn sensor noise) gives exactly what the python-can / per-sample paths give."""
import numpy as np
import can
from can.interfaces.socketcan.socketcan import build_can_frame

from plant_sim.hil import node as nodemod
from plant_sim.bus.codec import Codec
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant
from plant_sim.dbcfile import load_dbc, sensor_signals
from plant_sim.physics.sensors import STRUT_SIGNALS, StrutMeasurement, signal_format, strut_channels


def test_sensor_frames_equal_encode_sensors():
    codec = Codec()
    rng = np.random.default_rng(5)
    chans = strut_channels(load_params("seed"), 1e-3)
    for k in range(300):
        v = [float(rng.uniform(c.lo, c.hi)) for c in chans]   # within each part's range
        chs, act = bool(k & 1), bool(k & 2)
        ref = codec.encode_sensors(StrutMeasurement(*v[:3], 0.0, *v[3:]), k & 15, {"chassis": chs, "actuator": act})
        got = codec.encode_sensor_frames(v, k & 15, chs, act)
        assert got == [(m.arbitration_id, bytes(m.data)) for m in ref]


def test_raw_frames_are_python_cans():
    for fid, data in ((0x101, bytes(range(8))), (0x102, b"\x01\x02\x03\x04\x05"), (0x7F0, b"\x00\x01"),
                      (0x080, b"")):
        msg = can.Message(arbitration_id=fid, data=data, is_extended_id=False)
        assert nodemod._CAN_FRAME.pack(fid, len(data), 0, len(data), data) == build_can_frame(msg)


def test_received_frames_parse_as_python_can():
    node = nodemod.PlantNode.__new__(nodemod.PlantNode)
    node.can, node.iface = can, "vcan0"
    std = node._frame_from(build_can_frame(can.Message(arbitration_id=0x080, data=b"\x11\x22\x33",
                                                       is_extended_id=False)))
    assert (std.arbitration_id, std.data, std.dlc, std.is_extended_id) == (0x080, b"\x11\x22\x33", 3, False)
    ext = node._frame_from(build_can_frame(can.Message(arbitration_id=0x080, data=b"\x01",
                                                       is_extended_id=True)))
    assert isinstance(ext, can.Message) and ext.is_extended_id and ext.arbitration_id == 0x080
    rtr = node._frame_from(build_can_frame(can.Message(arbitration_id=0x300, is_remote_frame=True,
                                                       dlc=8, is_extended_id=False)))
    assert isinstance(rtr, can.Message) and rtr.is_remote_frame
    codec = Codec()
    assert codec.check(ext)            # an extended 0x080 is not a valid command


def test_frame_ok_and_decode_frame_match_check_and_decode():
    codec = Codec()
    rng = np.random.default_rng(3)
    good = [codec.encode_valve_cmd(float(v), float(f), k & 15, k & 15)
            for k, (v, f) in enumerate(zip(rng.uniform(-9, 9, 50), rng.uniform(-3000, 3000, 50)))]
    good += [codec.encode_status(k, state=k % 4, fault_flags=k) for k in range(16)]
    frames = []
    for m in good:
        d = bytes(m.data)
        frames += [(m.arbitration_id, d), (m.arbitration_id, bytes([d[0] ^ 1]) + d[1:]),
                   (m.arbitration_id, d[:-1]), (m.arbitration_id, d + b"\x00")]
    frames += [(0x7F0, b"\x01\x02"), (0x101, bytes(8))]
    for fid, d in frames:
        msg = can.Message(arbitration_id=fid, data=d, is_extended_id=False)
        ok = not codec.check(msg)
        assert codec.frame_ok(fid, d) == ok
        if ok:
            assert codec.decode_frame(fid, d) == codec.decode(msg, verify=False)


def test_sensor_frames_positional_equal_encode_frame():
    """encode_sensor_frames' positional packers (_Packer.pack_fields) give encode_frame's bytes,
    across each field's range, at its edges and beyond (where both fall back to cantools)."""
    codec = Codec()
    assert all(sp is not None for sp in codec._sensor_tx)     # the fast path is in use
    rng = np.random.default_rng(11)
    # each signal's field, physical units (an unsigned one drawn symmetric too, so that a negative
    # value is beyond its field)
    db = load_dbc()
    on_bus = {ch: (msg, sig) for msg, sig, ch in sensor_signals()}
    fmts = [signal_format(db, *on_bus[ch]) for ch in STRUT_SIGNALS]
    lim = [f.maximum for f in fmts]
    errors = 0
    for k in range(4000):
        scale = (0.5, 1.0, 1.0001, 2.0)[k % 4]               # inside, at and beyond the field
        values = [float(v) for v in rng.uniform(-1, 1, len(lim)) * np.array(lim) * scale]
        chs, act = bool(k & 1), bool(k & 2)
        try:
            ref = [codec.encode_frame("PLANT_Chassis", codec.sensor_signals(values, chs, 0), k, strict=False),
                   codec.encode_frame("PLANT_Actuator", codec.sensor_signals(values, act, 1), k, strict=False)]
        except Exception as e:  # noqa: BLE001 - cantools' own error for a value beyond the field
            ref = type(e)
        try:
            got = codec.encode_sensor_frames(values, k, chs, act)
        except Exception as e:  # noqa: BLE001
            got = type(e)
        assert got == ref, (values, k)
        errors += any(abs(v) > lo or (f.raw_min == 0 and v < 0) for v, lo, f in zip(values, lim, fmts))
    assert 100 < errors < 3900          # both paths were exercised: in the field and beyond it
