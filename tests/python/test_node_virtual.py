"""The plant node's bus code, unchanged, over python-can's `virtual` interface (no vcan, no kernel
CAN): an adapter change is a flag. The ECU on the other end is the fixed-point core through its
ctypes binding (plant_sim.control.fxcore), driven as the virtual ECU's lockstep port drives it:
the plant's frames into ecu_receive, one ecu_step per RIG_Tick, its frames back onto the bus."""
from __future__ import annotations

import os
import threading

import can
import numpy as np
import pytest

from plant_sim.bus.trace import ID_TICK
from plant_sim.control.fxcore import STATES, FxCore
from plant_sim.hil import node as nodemod
from plant_sim.physics import roads

STEPS = 400            # > the core's 20 ms qualification, so it has to go ACTIVE and control


class LockstepPort(threading.Thread):
    """What firmware/port/linux does in --lockstep, on a python-can bus: step on each RIG_Tick."""

    def __init__(self, bus: can.BusABC, core: FxCore) -> None:
        super().__init__(daemon=True)
        self.bus, self.core = bus, core
        self.stop = threading.Event()
        self.steps = 0
        self.rejected = 0

    def on_step(self, k: int, txs: list[can.Message]) -> None:
        """Called after the step on RIG_Tick k with the frames it sent (a hook for recorders)."""

    def before_step(self, k: int) -> None:
        """Called on RIG_Tick k before the core's step."""

    def on_frame(self, msg: can.Message, k: int) -> bool:
        """Called with every other frame before the core; True: the port took it (the core never
        sees it). k: the newest tick's index."""
        return False

    def on_accepted(self, msg: can.Message) -> None:
        """Called with every frame the core accepted."""

    def run(self) -> None:
        now_us, k = 0, -1
        while not self.stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is None:
                continue
            if msg.arbitration_id == ID_TICK:
                k = msg.data[0] | (msg.data[1] << 8)
                self.before_step(k)
                txs = self.core.tick(k * 1000)
                for tx in txs:
                    self.bus.send(tx)
                self.on_step(k, txs)
                self.steps += 1
                now_us = (k + 1) * 1000          # the next sample's frames come at t = (k+1) ms
            elif self.on_frame(msg, k):
                pass
            elif self.core.receive(msg, now_us) != 0:
                self.rejected += 1
            else:
                self.on_accepted(msg)


def test_node_runs_over_python_can_virtual_against_the_fixed_point_core() -> None:
    channel = f"plant-node-test-{os.getpid()}"
    core = FxCore("seed", mode="tdc")
    ecu_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    port = LockstepPort(ecu_bus, core)
    node = nodemod.PlantNode("seed", roads.from_spec("iso8608:C:20:1:1"), channel=channel,
                             interface="virtual", log=lambda s: None, progress_s=0.0)
    assert not node.fast_io                     # the raw-socket path is SocketCAN's only
    port.start()
    try:
        res = node.run(duration=STEPS / 1000)
    finally:
        port.stop.set()
        port.join(5.0)
        ecu_bus.shutdown()
    c, rec = res["counters"], res["rec"]
    assert port.steps == STEPS and port.rejected == 0
    assert c["sent_tick"] == STEPS and c["sent_chs"] == STEPS and c["sent_act"] == STEPS
    assert c["rx_cmd"] == STEPS and c["rx_cmd_bad"] == 0 and c["silent_steps"] == 0
    assert c["rx_status"] == STEPS // 10 and c["rx_status_bad"] == 0
    assert core.state == "ACTIVE"
    active = np.nonzero(rec["st_state"] == next(k for k, v in STATES.items() if v == "ACTIVE"))[0]
    assert active.size and active[0] < 40          # the core's 20 ms qualification + one status
    # commands come back: the LQR force reference of every ACTIVE step (0 in INIT), whatever the
    # ride scheduler then does with the valve and the bypass
    assert np.count_nonzero(rec["r"][:20]) == 0
    assert np.count_nonzero(rec["r"][active[0]:]) > 0.9 * (STEPS - active[0])


def test_unknown_interface_is_one_line_naming_the_valid_ones() -> None:
    with pytest.raises(nodemod.AdapterError) as e:
        nodemod.open_bus("pcann", "PCAN_USBBUS1", 1000000)
    msg = str(e.value)
    assert "\n" not in msg and "'pcann'" in msg and "pcan" in msg and "virtual" in msg


def test_an_adapter_that_is_not_there_is_one_line() -> None:
    with pytest.raises(nodemod.AdapterError) as e:
        nodemod.open_bus("socketcan", "nosuchcan9")
    assert "\n" not in str(e.value) and "nosuchcan9" in str(e.value)
