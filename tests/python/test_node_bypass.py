"""The plant node applies CMD_StrutActive to the plant's bypass valve: bypass_open = not
strut_active for every period with a valid command, and bypass open whenever it has none (before
the first command, a silent ECU, a command that fails its E2E check, a real-time timeout).
Against an in-process fake bus scripted per RIG_Tick; the plant is the real one, its step calls
recorded."""
from __future__ import annotations

import collections

import can
import pytest

from plant_sim.bus.codec import Codec
from plant_sim.hil import node as nodemod
from plant_sim.physics import roads


class _Spy:
    """The node's plant with every step's bypass_open argument recorded."""

    def __init__(self, plant) -> None:
        self._plant = plant
        self.bypass_open: list[bool] = []
        self.u: list[float] = []

    def step(self, u: float, zr_dot: float, bypass_open: bool = False) -> None:
        self.bypass_open.append(bypass_open)
        self.u.append(u)
        self._plant.step(u, zr_dot, bypass_open=bypass_open)

    def __getattr__(self, name):
        return getattr(self._plant, name)


def _drive(script, steps: int, realtime: bool = False, ecu_timeout_s: float = 0.5,
           silent_timeout_s: float = 0.1):
    """script(k) -> None (no answer to RIG_Tick k), or (voltage, strut_active, good_crc)."""
    codec = Codec()

    class FakeBus:
        def __init__(self, *args, **kwargs) -> None:
            self.q: collections.deque = collections.deque()
            self.k = 0

        def send(self, msg, timeout=None) -> None:
            if msg.arbitration_id == nodemod.ID_TICK or (realtime and msg.arbitration_id == nodemod.ID_ACT):
                a = script(self.k)
                if a is not None:
                    v, strut, good = a
                    cmd = codec.encode_valve_cmd(v, 0.0, self.k & 15, self.k & 15, strut_active=strut)
                    data = bytes(cmd.data) if good else bytes([cmd.data[0] ^ 0x5A]) + bytes(cmd.data[1:])
                    self.q.append(can.Message(arbitration_id=cmd.arbitration_id, data=data,
                                              is_extended_id=False))
                self.k += 1

        def recv(self, timeout=None):
            return self.q.popleft() if self.q else None

        def shutdown(self) -> None:
            pass

    real_bus, can.Bus = can.Bus, FakeBus
    try:
        node = nodemod.PlantNode("low_leak", roads.from_spec("iso8608:C:20:1:1"), realtime=realtime,
                                 log=lambda s: None, ecu_timeout_s=ecu_timeout_s,
                                 silent_timeout_s=silent_timeout_s,
                                 progress_s=0.0)
        spy = _Spy(node.plant)
        node.plant = spy
        res = node.run(duration=steps / 1000)
    finally:
        can.Bus = real_bus
    return spy, res


def test_lockstep_bypass_follows_command_and_opens_without_one():
    def script(k):
        if k < 3:
            return None                     # nothing received yet
        if k < 8:
            return (0.0, False, True)       # INIT: strut passive
        if k < 30:
            return (1.5, True, True)        # ACTIVE
        if k < 50:
            return None                     # ECU silent (the fake answers at once: a wait that
                                            # ends unanswered is the scripted silence, not load)
        if k < 70:
            return (-2.0, True, True)
        if k < 75:
            return (3.0, True, False)       # bad CRC: not a valid command
        return (0.5, True, True)

    spy, res = _drive(script, 90)
    # after a silence or the bad CRCs (a break in the counter sequence) the first command only
    # sets the node's counter reference: one closing the bypass applies from its successor on
    want = [not (8 <= k < 30 or 51 <= k < 70 or k >= 76) for k in range(90)]
    assert spy.bypass_open == want
    assert res["rec"]["strut"].tolist() == [0.0 if w else 1.0 for w in want]
    assert all(spy.u[k] == 0.0 for k in range(90) if k < 3 or 30 <= k < 50 or 70 <= k < 75)
    assert res["counters"]["rx_cmd_bad"] == 5 and res["counters"]["silent_episodes"] >= 2
    # the plant's own valve: open at the start (a parked car), closed 10 ms after the command
    # (close_time), open again 15 ms after the ECU fell silent (open_time)
    byp = res["rec"]["bypass_opening"]
    assert byp[0] == pytest.approx(1.0) and byp[29] == pytest.approx(0.0)
    assert byp[49] == pytest.approx(1.0) and byp[69] == pytest.approx(0.0)


def test_realtime_commands_that_stop_open_the_bypass():
    def script(k):
        return (1.0, True, True) if 5 <= k < 40 else None

    spy, res = _drive(script, 80, realtime=True)
    opened = spy.bypass_open
    assert all(opened[:5])                  # nothing received: passive
    assert not any(opened[8:40])            # the newest command holds the strut active
    assert all(opened[45:])                 # commands stopped: bypass open after 3 periods
