"""The plant node checks the ECU as the ECU checks the plant (plant_sim.hil.node, the comment
above ECHO_MAX_AGE): ECU_ValveCmd's alive counter and sensor echo, one command per RIG_Tick, a
second sender of an ECU or node ID detected at run time and reported, every frame received
counted, and a lockstep loop a flood cannot hold. Over python-can's `virtual` bus against scripted
ECUs (the real fixed-point core where the genuine ECU matters) and attackers on the same bus."""
from __future__ import annotations

import os
import threading
import time

import can
import numpy as np
import pytest

from plant_sim.bus.codec import Codec
from plant_sim.bus.trace import ID_ACT, ID_CHS, ID_CMD, ID_PLANT_AUTH, ID_TICK
from plant_sim.control.fxcore import FxCore
from plant_sim.hil import node as nodemod
from plant_sim.physics.sensors import StrutMeasurement
from plant_sim.physics import roads

from test_node_virtual import LockstepPort

ROAD = "iso8608:C:20:1:1"
V_FORGED = -9.876      # the attacker's command: near full valve voltage, bypass closed (a value
                       # the genuine ECU, whose commands are 1 mV steps of its law, does not send here)


class Attacker(threading.Thread):
    """Another node on the bus. mode 'masquerade': on every RIG_Tick, at once, the next
    ECU_ValveCmd counter after the newest genuine one with the newest chassis counter echoed
    (valid CRC, what a node that reads the bus can forge); 'flood': one fixed forged frame as fast
    as it can; 'chassis': forged PLANT_Chassis frames, one per tick."""

    def __init__(self, channel: str, mode: str, start_tick: int = 100) -> None:
        super().__init__(daemon=True)
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.mode, self.start_tick = mode, start_tick
        self.codec = Codec()
        self.stop = threading.Event()
        self.sent = 0

    def _send(self, msg: can.Message) -> None:
        self.bus.send(msg)
        self.sent += 1

    def run(self) -> None:
        last_cmd, last_chs, tick = 0, 0, -1
        forged = self.codec.encode_valve_cmd(V_FORGED, 0.0, 5, 0, strut_active=True)
        while not self.stop.is_set():
            if self.mode == "flood" and tick >= self.start_tick:
                self._send(forged)
                msg = self.bus.recv(0.0)
            else:
                msg = self.bus.recv(0.05)
            if msg is None:
                continue
            if msg.arbitration_id == ID_CMD:
                last_cmd = msg.data[1] & 0x0F
            elif msg.arbitration_id == ID_CHS:
                last_chs = msg.data[1] & 0x0F
            elif msg.arbitration_id == ID_TICK:
                tick = msg.data[0] | (msg.data[1] << 8)
                if tick < self.start_tick:
                    continue
                if self.mode == "masquerade":
                    self._send(self.codec.encode_valve_cmd(V_FORGED, 0.0, (last_cmd + 1) & 0x0F,
                                                           last_chs, strut_active=True))
                elif self.mode == "chassis":
                    self._send(self.codec.encode_sensors(StrutMeasurement(0.0, 0.0, 0.0, 0.0, 1.05e7, 1.05e7),
                                                        (tick + 1) & 0x0F)[0])


def _drive(mode: str | None, steps: int = 400, faults: list | None = None,
           port_cls: type[LockstepPort] = LockstepPort, auth_key: bytes | None = None):
    """The node against port_cls over the core (with auth_key: the aggregated MAC both ways, the
    port's filter takes PLANT_Auth as vecu --auth-key does) and the attacker `mode`."""
    channel = f"node-checks-{os.getpid()}-{mode}-{faults and faults[0]['kind']}-{port_cls.__name__}"
    core = FxCore("seed", mode="tdc")
    # the ECU's acceptance filter, as vecu sets CAN_RAW_FILTER: a flood of its own TX ID must not
    # queue up in front of its RIG_Tick (python-can filters in software, frame by frame)
    ids = (ID_CHS, ID_ACT, ID_TICK) + ((ID_PLANT_AUTH,) if auth_key is not None else ())
    rx_filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]
    ecu_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False, can_filters=rx_filters)
    port = port_cls(ecu_bus, core)
    attacker = Attacker(channel, mode) if mode else None
    logs: list[str] = []
    node = nodemod.PlantNode("seed", roads.from_spec(ROAD), channel=channel, interface="virtual", faults=faults,
                             log=logs.append, progress_s=0.0, ecu_timeout_s=0.5, auth_key=auth_key)
    port.start()
    if attacker:
        attacker.start()
    t0 = time.perf_counter()
    try:
        res = node.run(duration=steps / 1000)
    finally:
        wall = time.perf_counter() - t0
        port.stop.set()
        port.join(5.0)
        ecu_bus.shutdown()
        if attacker:
            attacker.stop.set()
            attacker.join(5.0)
            attacker.bus.shutdown()
    return res, logs, wall, port, attacker


def _second_sender_events(res, name: str) -> list:
    return [e for e in res["events"] if e["event"] == "second_sender" and e["id"] == name]


def test_clean_bus_has_no_second_sender_and_every_command_accepted():
    res, logs, _, port, _ = _drive(None)
    c = res["counters"]
    assert not [e for e in res["events"] if e["event"] in ("second_sender", "cmd_echo_stale")], res["events"]
    assert all(v == 0 for v in c["second_sender_frames"].values())
    assert c["rx_cmd"] == c["rx_frames_ECU_ValveCmd"] == port.steps
    assert c["rx_cmd_repeated"] == c["rx_cmd_extra"] == c["rx_cmd_echo_stale"] == c["conflict_steps"] == 0


def test_masquerading_sender_is_reported_and_never_drives_the_valve():
    """The issue's case: a second ECU_ValveCmd sender with a valid CRC at +10 V, here one that
    even sends the next counter before the genuine frame. The node reports it (log line, event,
    counters), applies the forged command in at most the one period its frame came first, and
    keeps the strut passive (0 V, bypass open) while the attack lasts."""
    res, logs, wall, port, attacker = _drive("masquerade")
    c, rec = res["counters"], res["rec"]
    ev = _second_sender_events(res, "ECU_ValveCmd")
    assert ev and ev[0]["t"] >= attacker.start_tick * 1e-3
    assert any("second sender of ECU_ValveCmd" in ln for ln in logs)
    assert c["second_sender_frames"]["ECU_ValveCmd"] > 0
    assert int(np.sum(np.isclose(rec["u"], V_FORGED))) <= 1
    # passive while the attack lasts (how long that is depends on the attacker thread's share
    # of the interpreter on a loaded machine: a period with a command applied needs CONFLICT_HOLD
    # periods without a sign of the attacker)
    assert c["conflict_steps"] >= nodemod.CONFLICT_HOLD
    # every command frame of both senders received and counted, none lost unnoticed
    assert c["rx_frames_ECU_ValveCmd"] == port.steps + attacker.sent
    assert wall < 60.0


def test_flooding_sender_cannot_stall_lockstep():
    """A fixed forged ECU_ValveCmd (valid CRC, +10 V) sent as fast as the attacker can: the
    counter repeats, the node reports it and stays passive, and the drive still finishes (the
    drain is bounded; the genuine answer ends each period's wait)."""
    res, logs, wall, port, attacker = _drive("flood", steps=300)
    c, rec = res["counters"], res["rec"]
    assert _second_sender_events(res, "ECU_ValveCmd")
    assert c["samples"] == 300 and port.steps == 300
    assert int(np.sum(np.isclose(rec["u"], V_FORGED))) <= 1
    assert c["conflict_steps"] >= nodemod.CONFLICT_HOLD
    assert c["rx_cmd_repeated"] + c["rx_cmd_extra"] > 0
    assert wall < 60.0


def test_frames_with_the_nodes_own_id_are_a_second_sender():
    res, logs, _, port, attacker = _drive("chassis", steps=200)
    c = res["counters"]
    assert _second_sender_events(res, "PLANT_Chassis")
    assert c["second_sender_frames"]["PLANT_Chassis"] == c["rx_frames_PLANT_Chassis"] == attacker.sent > 0


def _scripted(answer, steps: int = 60, forged_tick_at: int | None = None):
    """The node against a scripted lockstep ECU: answer(k, last_chassis_counter) -> list of
    (counter, echo, voltage, strut) commands sent for RIG_Tick k; forged_tick_at: a RIG_Tick of
    another sender on the bus before the answer to that tick."""
    channel = f"node-script-{os.getpid()}-{id(answer)}"
    ecu = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    codec = Codec()
    stop = threading.Event()

    def serve():
        last_chs = 0
        while not stop.is_set():
            msg = ecu.recv(0.05)
            if msg is None:
                continue
            if msg.arbitration_id == ID_CHS:
                last_chs = msg.data[1] & 0x0F
            elif msg.arbitration_id == ID_TICK:
                k = msg.data[0] | (msg.data[1] << 8)
                if k == forged_tick_at:
                    ecu.send(codec.encode_tick(k))
                for ctr, echo, v, strut in answer(k, last_chs):
                    ecu.send(codec.encode_valve_cmd(v, 0.0, ctr, echo, strut_active=strut))

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    node = nodemod.PlantNode("seed", roads.from_spec(ROAD), channel=channel, interface="virtual",
                             log=lambda s: None, progress_s=0.0, ecu_timeout_s=0.5,
                             silent_timeout_s=0.05)
    try:
        return node.run(duration=steps / 1000)
    finally:
        stop.set()
        th.join(5.0)
        ecu.shutdown()


def test_a_command_on_stale_sensor_data_does_not_close_the_bypass():
    """From k = 30 the 'ECU' echoes the chassis counter of 8 periods ago (beyond the ECU's own
    tolerance of 3): commands that close the bypass are refused, passive ones still apply."""
    def answer(k, last_chs):
        if k < 30:
            return [(k & 15, last_chs, 1.0, True)]
        if k < 45:
            return [(k & 15, (last_chs - 8) & 15, 1.0, True)]
        return [(k & 15, (last_chs - 8) & 15, 0.5, False)]

    res = _scripted(answer)
    c, rec = res["counters"], res["rec"]
    assert c["rx_cmd_echo_stale"] == 15
    assert np.all(rec["strut"][30:45] == 0) and np.all(rec["u"][30:45] == 0.0)
    # (the scripted ECU closes the bypass from its first command, which the node applies from
    # the second on: the first command after a break only sets the counter reference)
    assert np.all(rec["u"][45:] == 0.5) and np.all(rec["strut"][1:30] == 1)
    assert [e["event"] for e in res["events"]].count("cmd_echo_stale") == 1


def test_repeated_counter_is_refused_and_a_restart_resynchronises():
    """A repeated CMD_Counter in consecutive ticks is a second sender (refused, passive for the
    hold); a counter that starts again after a silence (an ECU restart) sets the reference, and
    its first command, which closes the bypass, applies from its successor on."""
    def answer(k, last_chs):
        if k == 20:
            return [(19 & 15, last_chs, 1.0, True)]     # the counter of tick 19 again
        if 45 <= k < 50:
            return []                                    # silent
        ctr = (k - 50) & 15 if k >= 50 else k & 15       # restarted at 0
        return [(ctr, last_chs, 1.0, True)]

    res = _scripted(answer, steps=80)
    c, rec = res["counters"], res["rec"]
    assert c["rx_cmd_repeated"] == 1
    assert np.all(rec["u"][20:20 + nodemod.CONFLICT_HOLD] == 0.0)
    assert np.all(rec["u"][20 + nodemod.CONFLICT_HOLD:45] == 1.0)
    assert rec["u"][50] == 0.0 and np.all(rec["u"][51:] == 1.0)
    # references set: the start; tick 23 (the refused repeat kept 19 as the reference, so 21 and 22
    # were jumps, refused: inside the hold anyway); the restart at 50
    assert c["rx_cmd_resync"] == 3 and c["rx_cmd_counter_jumps"] == 2 and c["rx_cmd_repeated"] == 1


def test_a_late_answer_then_the_next_is_the_ecu_catching_up_not_a_second_sender():
    """Lockstep under load: the ECU's answer to tick 30 comes after the node's wait, together with
    its answer to tick 31 (consecutive counters): no second sender, no conflict."""
    def answer(k, last_chs):
        if k == 30:
            return []
        if k == 31:
            return [(30 & 15, last_chs, 1.0, True), (31 & 15, last_chs, 1.0, True)]
        return [(k & 15, last_chs, 1.0, True)]

    res = _scripted(answer)
    c = res["counters"]
    assert c["rx_cmd_extra"] == c["rx_cmd_repeated"] == c["conflict_steps"] == 0
    assert not [e for e in res["events"] if e["event"] == "second_sender"]


def test_the_overflow_count_is_read_beside_python_cans_timestamp():
    """SocketCAN hands each frame its SO_TIMESTAMPNS (python-can asks for it) and the SO_RXQ_OVFL
    count: rx_lost is the latter."""
    import socket
    import struct

    class Sock:
        def recvmsg(self, n, anc, flags):
            frame = nodemod._CAN_FRAME.pack(ID_CMD, 0, 0, 0, b"")
            return frame, [(socket.SOL_SOCKET, 35, struct.pack("=qq", 1797524185, 5)),
                           (socket.SOL_SOCKET, nodemod._SO_RXQ_OVFL, struct.pack("=I", 7))], 0, None

    node = nodemod.PlantNode.__new__(nodemod.PlantNode)
    node.can, node.iface, node._sock, node._anc_size, node.c = can, "vcan0", Sock(), 64, {"rx_lost": 0}
    assert node._recv_ready().arbitration_id == ID_CMD and node.c["rx_lost"] == 7


def test_after_an_unanswered_tick_a_late_answer_is_not_taken_for_this_ticks():
    """The CI case (low_leak, ECU restarted during the safe-state drive, 2026-12-17): the
    restarted ECU's first answer came after the node's wait, and from then on the node took each
    answer to tick k-1 as the answer to tick k, one sample of delay more than the law is designed
    for, for ~200 periods. Here the 'ECU' is silent for ticks 45-49, its answer to tick 50 comes
    only with its answer to tick 51: the node applies tick 51's own command, not tick 50's."""
    def v(k):
        return round(0.01 * k, 3)

    def answer(k, last_chs):
        if 45 <= k <= 50:
            return []
        if k == 51:
            return [(0, (last_chs - 1) & 15, v(50), True), (1, last_chs, v(51), True)]
        return [((k - 50) & 15 if k > 51 else k & 15, last_chs, v(k), True)]

    res = _scripted(answer, steps=80)
    c, rec = res["counters"], res["rec"]
    assert c["rx_cmd_late"] == 1
    mv = 1e-3      # CMD_Voltage's scale (DBC): the voltages below are whole mV
    assert abs(rec["u"][51] - v(51)) < mv / 2 and rec["strut"][51] == 1
    assert np.allclose(rec["u"][52:80], [v(k) for k in range(52, 80)], rtol=0, atol=mv / 2)
    assert c["rx_cmd_extra"] == c["rx_cmd_repeated"] == c["conflict_steps"] == 0


def test_after_a_forged_tick_a_late_answer_is_not_taken_for_this_ticks():
    """The tick flood of the bus test: an ECU that answered forged RIG_Ticks can run a command
    behind, each answer to tick k-1 arriving after RIG_Tick k, which the node would take for tick
    k's. Here a forged RIG_Tick comes at tick 30 and
    the 'ECU' answers tick k-1 at tick k for ticks 31-33, catching up at 34: the node applies no
    answer to an earlier tick (rx_cmd_late), and tick 34's own command."""
    def v(k):
        return round(0.01 * k, 3)

    def answer(k, last_chs):
        # tick 30: its answer to the forged tick (counter 30), its own held back (31) ...
        if 31 <= k <= 34:
            late = [(k & 15, (last_chs - 1) & 15, v(k - 1), True)]
            return late + ([((k + 1) & 15, last_chs, v(k), True)] if k == 34 else [])
        return [((k + (k > 34)) & 15, last_chs, v(k), True)]

    res = _scripted(answer, steps=60, forged_tick_at=30)
    c, rec = res["counters"], res["rec"]
    assert c["second_sender_frames"]["RIG_Tick"] == 1
    assert c["rx_cmd_late"] == 4
    mv = 1e-3
    assert not any(abs(rec["u"][k] - v(k - 1)) < mv / 2 for k in range(31, 34))
    assert abs(rec["u"][34] - v(34)) < mv / 2
    assert np.allclose(rec["u"][35:60], [v(k) for k in range(35, 60)], rtol=0, atol=mv / 2)


def test_a_forged_counter_jump_ahead_of_the_genuine_answer_is_never_applied():
    """The cmd_flood case of the bus test (one run: a forged command applied at 4516 ms and a
    command again at 4517): a forged CRC-valid ECU_ValveCmd with a counter jump is read first in
    the wait for tick 30 (a flood frame queued before the tick) and the ECU's answer to 30 only
    after tick 31 was sent (the node had run on). The node must neither apply the forged frame nor
    take the genuine stream back as another 'jump': the jump is refused and the reference kept,
    so the ECU's answer is the successor and the forged voltage is never on the valve."""
    def answer(k, last_chs):
        if k == 30:
            return [((30 + 8) & 15, last_chs, V_FORGED, False)]          # forged, ahead of the ECU
        if k == 31:
            return [(30 & 15, last_chs, 1.0, True), (31 & 15, last_chs, 1.0, True)]
        return [(k & 15, last_chs, 1.0, True)]

    res = _scripted(answer)
    c, rec = res["counters"], res["rec"]
    assert not np.any(np.isclose(rec["u"], V_FORGED)), np.flatnonzero(np.isclose(rec["u"], V_FORGED))
    assert rec["u"][30] == 0.0 and rec["strut"][30] == 0          # nothing the ECU sent for 30 in time
    assert np.all(rec["u"][31:] == 1.0) and np.all(rec["u"][1:30] == 1.0)
    assert c["rx_cmd_counter_jumps"] == 1
    assert any(e["event"] == "cmd_counter_jump" for e in res["events"])


@pytest.mark.parametrize("lag", [1, 3, 7, 16])
def test_a_replayed_genuine_command_is_applied_only_where_e2e_cannot_tell(lag):
    """An attacker re-sends, before the ECU's answer to tick 40, the ECU's command of `lag` ticks
    before (valid CRC, its echo). What the counter tells: lag 1 repeats the newest counter and lag
    2..4 lies 1..3 behind it: a second sender, the hold (nothing applied); lag 7 is a jump: refused,
    the ECU's answer applied; lag 16 carries exactly the expected counter and a fitting echo, which
    E2E cannot tell from the ECU's: applied for that one period, and the ECU's answer, repeating
    its counter, starts the hold, so never in two consecutive periods."""
    sent: dict[int, tuple[int, int, float, bool]] = {}

    def answer(k, last_chs):
        sent[k] = (k & 15, last_chs, round(1.0 + 0.01 * k, 3), True)
        return [sent[k - lag], sent[k]] if k == 40 else [sent[k]]

    res = _scripted(answer)
    c, u = res["counters"], res["rec"]["u"]
    assert np.allclose(u[1:40], [sent[k][2] for k in range(1, 40)], atol=5e-4)   # 1 mV LSB
    hold = slice(41, 40 + nodemod.CONFLICT_HOLD)
    if lag == 7:
        assert u[40] == pytest.approx(sent[40][2], abs=5e-4)
        assert c["rx_cmd_counter_jumps"] == 1 and c["conflict_steps"] == 0
    elif lag == 16:
        assert u[40] == pytest.approx(sent[24][2], abs=5e-4)
        assert np.all(u[hold] == 0.0) and c["rx_cmd_repeated"] == 1
    else:
        assert np.all(u[40:60] == 0.0) and c["rx_cmd_repeated" if lag == 1 else "rx_cmd_behind"] == 1
    assert _second_sender_events(res, "ECU_ValveCmd") or lag == 7
