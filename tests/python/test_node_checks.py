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

from plant_sim.bus.codec import Codec
from plant_sim.bus.trace import ID_CHS, ID_CMD, ID_TICK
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


def _drive(mode: str | None, steps: int = 400):
    channel = f"node-checks-{os.getpid()}-{mode}"
    core = FxCore("seed", mode="tdc")
    ecu_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    port = LockstepPort(ecu_bus, core)
    attacker = Attacker(channel, mode) if mode else None
    logs: list[str] = []
    node = nodemod.PlantNode("seed", roads.from_spec(ROAD), channel=channel, interface="virtual",
                             log=logs.append, progress_s=0.0, ecu_timeout_s=0.5)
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


def _scripted(answer, steps: int = 60):
    """The node against a scripted lockstep ECU: answer(k, last_chassis_counter) -> list of
    (counter, echo, voltage, strut) commands sent for RIG_Tick k."""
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
    assert np.all(rec["u"][45:] == 0.5) and np.all(rec["strut"][:30] == 1)
    assert [e["event"] for e in res["events"]].count("cmd_echo_stale") == 1


def test_repeated_counter_is_refused_and_a_restart_resynchronises():
    """A repeated CMD_Counter in consecutive ticks is a second sender (refused, passive for the
    hold); a counter that starts again after a silence (an ECU restart) is taken."""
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
    assert np.all(rec["u"][50:] == 1.0) and c["rx_cmd_counter_jumps"] >= 1 and c["rx_cmd_repeated"] == 1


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
