"""The attack fault kinds of the plant node (issue 14; plant_sim.hil.node ATTACK_FAULTS): the frames
each one puts on the bus, checked with the project's codec (E2E check, alive counter), and the
one-line errors of their specs. The bus-level reactions of the ECU are tests/hil/test_attacks.py."""
from __future__ import annotations

import pytest

from plant_sim.bus.codec import Codec
from plant_sim.bus.trace import ID_ACT, ID_CHS, ID_TICK
from plant_sim.hil import node as nodemod
from plant_sim.physics import roads

ROAD = "iso8608:B:10:1:1"
KS = 100        # every attack here starts at sample 100 (0.1 s) and lasts 100 samples
CODEC = Codec()


def _node(fault: dict, channel: str) -> nodemod.PlantNode:
    f = dict(start=KS / 1000, end=(KS + 100) / 1000, target="chassis") | fault
    return nodemod.PlantNode("seed", roads.from_spec(ROAD), channel=channel, interface="virtual",
                             faults=[f], log=lambda s: None)


def _frames(node: nodemod.PlantNode, k0: int, k1: int) -> dict[int, list[tuple[int, bytes]]]:
    """The frames the node sends per sample k0..k1-1 (after its fault schedule)."""
    out = {}
    for k in range(k0, k1):
        out[k] = node._sensor_frames(k, k * 1e-3)[1]
    node.bus.shutdown()
    return out


def _ctr(data: bytes) -> int:
    return data[1] & 0x0F


def _chs(frames: list[tuple[int, bytes]]) -> list[bytes]:
    return [d for fid, d in frames if fid == ID_CHS]


@pytest.mark.parametrize("fault, lead", [(dict(kind="masquerade"), 0), (dict(kind="masquerade_lead"), 1),
                                         (dict(kind="masquerade_lead", lead=2), 2)])
def test_masquerade_sends_the_expected_counter_first_on_other_data(request, fault, lead):
    """masquerade: the counter the receiver expects next (the genuine frame's) first;
    masquerade_lead: `lead` ahead of it."""
    fr = _frames(_node(fault, request.node.name), KS - 1, KS + 3)
    assert len(_chs(fr[KS - 1])) == 1
    for k in range(KS, KS + 3):
        fake, real = _chs(fr[k])
        assert CODEC.frame_ok(ID_CHS, fake) and CODEC.frame_ok(ID_CHS, real)
        assert _ctr(fake) == (k + lead) & 0xF and _ctr(real) == k & 0xF and fake[2:] != real[2:]
        assert [d for fid, d in fr[k] if fid == ID_ACT] and len(fr[k]) == 3   # actuator untouched


def test_counter_jump_sends_plus_8_before_each_genuine_frame(request):
    fr = _frames(_node(dict(kind="counter_jump"), request.node.name), KS, KS + 3)
    for k in range(KS, KS + 3):
        fake, real = _chs(fr[k])
        assert CODEC.frame_ok(ID_CHS, fake) and _ctr(fake) == (k + 8) & 0xF and _ctr(real) == k & 0xF
        assert fake[2:] == real[2:]


@pytest.mark.parametrize("step", [2, 3])
def test_counter_skip_advances_step_per_frame(request, step):
    fr = _frames(_node(dict(kind="counter_skip", step=step), request.node.name), KS, KS + 5)
    ctrs = [_ctr(_chs(fr[k])[0]) for k in range(KS, KS + 5)]
    assert all(CODEC.frame_ok(ID_CHS, _chs(fr[k])[0]) for k in fr)
    assert [(b - a) & 0xF for a, b in zip(ctrs, ctrs[1:])] == [step] * 4


def test_sparse_keeps_one_frame_in_every_and_its_counter(request):
    node = _node(dict(kind="sparse", every=3), request.node.name)
    fr = _frames(node, KS, KS + 9)
    kept = [k for k in fr if _chs(fr[k])]
    assert kept == [KS, KS + 3, KS + 6] and all(_ctr(_chs(fr[k])[0]) == k & 0xF for k in kept)
    assert node.c["dropped_by_fault"] == 6


def test_slow_sender_counts_its_own_frames(request):
    fr = _frames(_node(dict(kind="slow", every=3), request.node.name), KS, KS + 9)
    kept = [k for k in fr if _chs(fr[k])]
    assert kept == [KS, KS + 3, KS + 6]
    assert [_ctr(_chs(fr[k])[0]) for k in kept] == [(KS + i) & 0xF for i in range(3)]
    assert all(CODEC.frame_ok(ID_CHS, _chs(fr[k])[0]) for k in kept)


def test_replay_sends_the_frame_of_lag_samples_before(request):
    fr = _frames(_node(dict(kind="replay", lag=16), request.node.name), KS - 20, KS + 3)
    for k in range(KS, KS + 3):
        old, real = _chs(fr[k])
        assert old == _chs(fr[k - 16])[0] and _ctr(old) == _ctr(real)


def test_tick_restart_restarts_the_index_at_0(request):
    node = _node(dict(kind="tick_restart", end=(KS + 1) / 1000), request.node.name)
    node.bus.shutdown()
    assert [node._tick_index(k) for k in (KS - 1, KS, KS + 1, KS + 500)] == [KS - 1, 0, 1, 500]
    assert CODEC.decode_frame(*node.codec.tick(node._tick_index(KS + 5)))["TICK_Index"] == 5
    assert node.codec.tick(0)[0] == ID_TICK


@pytest.mark.parametrize("spec, words", [
    ("masqerade:1:2", ["unknown fault kind 'masqerade'", "masquerade", "tick_flood"]),
    ([dict(kind="counter_skip", start=1, end=2, step=1)], ["step must be an integer 2..15, got 1"]),
    ([dict(kind="replay", start=1, end=2, lag="x")], ["lag must be an integer 1..255"]),
    ("sparse:1:2:chassis:1", ["every must be >= 2"]),
    ([dict(kind="tick_flood", start=1, end=2, id="050")], ["no key 'id'", "gap_ms"]),
])
def test_attack_spec_errors_are_one_line(spec, words):
    with pytest.raises(nodemod.FaultError) as e:
        nodemod.parse_faults(spec)
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_node_never_applies_a_command_beyond_the_dbc_range(request):
    """A CRC-valid ECU_ValveCmd with CMD_Voltage 10.46 V (a random frame that passed CRC-8, seen in
    the bus test's cmd_flood): rejected and reported as a second sender; an in-range one passes."""
    node = _node(dict(kind="drop", start=1.0, end=1.1), request.node.name)
    node.bus.shutdown()
    st = {"status": None, "status_k": -1, "flags_acc": 0, "answered": False}
    node._tick_sent = 5
    node._chs_sent_k[5] = 5
    forged = dict(CMD_CRC=0, CMD_Counter=13, CMD_SensorCounter=5, CMD_Voltage=10.46, CMD_ForceRef=0, CMD_StrutActive=0)
    assert node._check_cmd(forged, 5, st) is None and not st["answered"]
    assert node.c["rx_cmd_implausible"] == 1 and node.second_sender_frames["ECU_ValveCmd"] == 1
    assert any(e["event"] == "second_sender" and "CMD_Voltage outside" in e["why"] for e in node.events)
    node._conflict_until = -1
    ok = dict(forged, CMD_Voltage=-9.99)
    assert node._check_cmd(ok, 5, st) == ok


@pytest.mark.parametrize("fault, sig, want", [
    (dict(kind="strut_stuck", channel="body_accel"), "CHS_BodyAccel", None),
    (dict(kind="strut_dropout", channel="height"), "CHS_Travel", 0.0),
    (dict(kind="strut_saturated", channel="wheel_accel", value=-1), "CHS_WheelAccel", -490.0),
    (dict(kind="strut_saturated", channel="pressure_a"), "ACT_PressureA", 4095 * 8545.0)])
def test_strut_faults_reach_the_bus(request, fault, sig, want):
    """A strut-sensor fault (issue 17) acts in the node's StrutSensors: from its start the
    channel's signal on the bus is one constant (stuck: the last reading before; dropout: 0;
    saturated: the part's rail, within the signal's field), before it the part's noise moves it."""
    fr = _frames(_node(fault, request.node.name), 0, KS + 50)   # StrutSensors count samples from 0
    got = {k: CODEC.decode(_msg(d, fid)) for k, frames in fr.items() for fid, d in frames
           if fid == (ID_ACT if sig.startswith("ACT") else ID_CHS)}
    before = [float(got[k][sig]) for k in range(KS - 20, KS)]
    during = [float(got[k][sig]) for k in range(KS, KS + 50)]
    assert len(set(before)) > 1 and len(set(during)) == 1
    assert during[0] == (before[-1] if want is None else pytest.approx(want, rel=1e-3))


def _msg(data: bytes, fid: int):
    import can
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False)
