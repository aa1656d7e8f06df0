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


def _monitor_trace(k_verdict: int, flag: str, reason: int) -> Trace:
    """A lockstep trace of an ECU whose sensor monitor gave its verdict at step k_verdict: ACTIVE at
    1 V before, then DEGRADED with the flag and ST_SensMon `reason` in every ECU_Status, the strut
    passive and the valve ramped at 0.2 V per step, FAILSAFE at 0 V."""
    codec = Codec()
    frames = []
    for k in range(STEPS):
        t = k * 1e-3
        after = k >= k_verdict
        v = max(0.0, 1.0 - 0.2 * (k - k_verdict + 1)) if after else 1.0
        state = (3 if v == 0.0 else 2) if after else 1
        for fid, data in (codec.encode_frame("RIG_Tick", {"TICK_Index": k}),):
            frames.append(Frame(t, "vcan0", fid, False, False, data))
        cmd = codec.encode_valve_cmd(v, 0.0, k, k, strut_active=not after)
        frames.append(Frame(t + 1e-5, "vcan0", cmd.arbitration_id, False, False, bytes(cmd.data)))
        if k % 10 == 0:
            st = codec.encode_status(k // 10, state, fault_flags=rig.FLAG[flag] if after else 0,
                                     sens_mon=reason if after else 0)
            frames.append(Frame(t + 2e-5, "vcan0", st.arbitration_id, False, False, bytes(st.data)))
    return Trace(frames, [])


def test_a_strut_fault_wants_its_sides_flag_and_its_reason():
    """A strut_* fault (plant_sim.hil.strut_faults): detected by the flag of the channel's side,
    and ST_SensMon (by its DBC name) must be the fault's reason; latched (no recovery needed)."""
    rec = {"u": np.zeros(STEPS), "ecu_alive": np.ones(STEPS), "strut": np.zeros(STEPS)}
    stuck = Fault("strut_stuck", 0.1, 0.2, params={"channel": "body_accel"})
    (r,) = rig.fault_report(_monitor_trace(137, "CHS_SENSOR", 1), [stuck], rec, [])
    assert r["expected_flags"] == rig.FLAG["CHS_SENSOR"]
    assert (r["sens_mon"], r["expected_sens_mon"]) == ("STUCK", "STUCK")
    assert r["detect_ms"] == 40 and r["passive_ms"] == 37 and r["zero_v_ms"] == 41
    assert r["recover_ms"] is None and r["ok"] is True
    (r,) = rig.fault_report(_monitor_trace(137, "CHS_SENSOR", 2), [stuck], rec, [])
    assert r["sens_mon"] == "SATURATED" and r["ok"] is False            # the wrong reason
    wheel = Fault("strut_stuck", 0.1, 0.2, params={"channel": "wheel_accel"})
    (r,) = rig.fault_report(_monitor_trace(137, "CHS_SENSOR", 1), [wheel], rec, [])
    assert r["expected_flags"] == rig.FLAG["ACT_SENSOR"] and r["detect_ms"] is None and r["ok"] is False
