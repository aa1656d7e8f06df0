"""plant_sim.hil.rig.fault_report on traces the ECU left silent: no ECU_Status or ECU_ValveCmd at
all (an ECU that never came up) still gives a per-fault verdict instead of a numpy TypeError."""
from __future__ import annotations

import numpy as np

from plant_sim.bus.codec import Codec
from plant_sim.bus.trace import Frame, Trace
from plant_sim.hil import rig
from plant_sim.hil.node import Fault

STEPS = 300


def _ticks_only() -> Trace:
    codec = Codec()
    frames = []
    for k in range(STEPS):
        fid, data = codec.encode_frame("RIG_Tick", {"TICK_Index": k})
        frames.append(Frame(k * 1e-3, "vcan0", fid, False, False, data))
    return Trace(frames, [])


def test_a_trace_without_ecu_frames_fails_every_flagged_fault_and_does_not_crash():
    rec = {"u": np.zeros(STEPS), "ecu_alive": np.zeros(STEPS), "strut": np.zeros(STEPS)}
    reps = rig.fault_report(_ticks_only(), [Fault("crc", 0.05, 0.1), Fault("burst", 0.1, 0.15)], rec, [])
    assert [r["kind"] for r in reps] == ["crc", "burst"]
    for r in reps:
        assert r["expected_flags"] != 0
        assert r["detect_ms"] is None and r["flags_seen"] == 0   # nothing reported the fault
        assert r["zero_v_ms"] is None and r["recover_ms"] is None
        assert r["ok"] is False


def test_a_killed_ecu_without_status_frames_is_judged_from_the_plants_record():
    rec = {"u": np.zeros(STEPS), "ecu_alive": np.zeros(STEPS), "strut": np.zeros(STEPS)}
    (r,) = rig.fault_report(_ticks_only(), [Fault("kill_ecu", 0.05, 0.1)], rec, [])
    assert r["zero_v_ms"] == 0 and r["passive_ms"] == 0 and r["strut_closed_in_safe_state"] == 0
    assert r["recover_ms"] is None and r["ok"] is False     # it never came back on the bus
