"""plant_sim.hil.rig.fault_report on traces the ECU left silent: no ECU_Status or ECU_ValveCmd at
all (an ECU that never came up) still gives a per-fault verdict instead of a numpy TypeError; and on
a tick flood and a tick restart it judges the plant node's genuine ticks (issue 14)."""
from __future__ import annotations

import numpy as np

from plant_sim.bus.codec import Codec
from plant_sim.bus.trace import Frame, Trace
from plant_sim.bus.flags import FLAG, signals
from plant_sim.dbcfile import value_table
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


# A lockstep drive of an ECU that handles a tick flood and a tick restart correctly, on the
# genuine tick clock: the report must say so (it judged the raw trace, where a forged tick moves
# the clock and a restarted index sends it back, and printed FAIL for both).
N_DRIVE = 600
FLOOD = (200, 300)          # ms: cangen's forged RIG_Tick from the flood's first one
FLOOD_LAUNCH = 195          # the rig launches cangen here; the first forged tick is on the bus at FLOOD[0]
RESTART = 450               # the node's tick index restarts at 0 here
FORGED_PER_STEP = 4
SAFE_AFTER = 3              # steps from the first forged tick / the restart to the safe reaction
QUALIFY = 25                # steps to ACTIVE again after the last forged tick / the restart


def _drive(ecu_reacts: bool = True) -> tuple[Trace, dict, int]:
    """(trace, plant record, forged ticks): ECU_ValveCmd every step, ECU_Status every 10; during
    the flood each genuine tick is followed by forged ones (random index, never the next genuine
    one), each answered with a command as vecu does."""
    codec = Codec()
    rng = np.random.default_rng(3)
    ctr = {"RIG_Tick": 0, "ECU_ValveCmd": 0, "ECU_Status": 0}
    frames: list[Frame] = []
    t = [0.0]

    def put(name: str, sig: dict) -> None:
        fid, data = codec.encode_frame(name, sig, None if name == "RIG_Tick" else ctr[name])
        ctr[name] += 1
        t[0] += 1e-5
        frames.append(Frame(t[0], "vcan0", fid, False, False, data))

    def answer(k: int) -> None:
        flood_safe = FLOOD[0] + SAFE_AFTER <= k < FLOOD[1] + QUALIFY
        restart_safe = RESTART <= k < RESTART + QUALIFY
        safe = ecu_reacts and (flood_safe or restart_safe)
        put("ECU_ValveCmd", {"CMD_SensorCounter": 0, "CMD_Voltage": 0.0 if safe else 1.0,
                             "CMD_ForceRef": 0, "CMD_StrutActive": 0 if safe else 1})
        if k % 10 == 0:
            state = ("FAILSAFE" if flood_safe else "DEGRADED") if safe else "ACTIVE"
            sig = {s.name: 0 for s in codec.db.get_message_by_name("ECU_Status").signals
                   if s.name not in ("ST_CRC", "ST_Counter")}
            sig.update(signals(FLAG["TICK_BACK"] if safe else 0), ST_State=STATE[state])
            put("ECU_Status", sig)

    forged = 0
    for k in range(N_DRIVE):
        t[0] = k * 1e-3
        put("RIG_Tick", {"TICK_Index": (k - RESTART if k >= RESTART else k) & 0xFFFF})
        answer(k)
        if FLOOD[0] <= k < FLOOD[1]:
            for _ in range(FORGED_PER_STEP):
                idx = int(rng.integers(0, 0x10000))
                if idx == (k + 1) & 0xFFFF:
                    continue
                put("RIG_Tick", {"TICK_Index": idx})
                forged += 1
                answer(k)
    rec = {"u": np.zeros(N_DRIVE), "ecu_alive": np.ones(N_DRIVE), "strut": np.ones(N_DRIVE)}
    return Trace(frames, []), rec, forged


STATE = {v: k for k, v in value_table("ECU_Status", "ST_State").items()}
FAULTS = [Fault("tick_flood", FLOOD_LAUNCH / 1000, FLOOD[1] / 1000), Fault("tick_restart", RESTART / 1000, (RESTART + 10) / 1000)]


def test_a_tick_flood_and_restart_handled_on_the_genuine_clock_are_reported_ok():
    tr, rec, forged = _drive()
    flood, restart = rig.fault_report(tr, FAULTS, rec, [])
    assert flood["forged_ticks"] == restart["forged_ticks"] == forged > 0
    # the flood's window starts with its first forged tick, the clock is the genuine one
    assert flood["start_ms"] == FLOOD[0] and flood["end_ms"] == FLOOD[1]
    assert flood["detect_ms"] <= flood["bounds_ms"]["detect"] and flood["strut_closed_in_safe_state"] == 0
    assert flood["ok"] and restart["ok"], (flood, restart)
    assert restart["detect_ms"] == 0 and restart["recover_ms"] <= restart["bounds_ms"]["recover"]


def test_an_ecu_that_ignores_the_flood_and_restart_is_still_reported_fail():
    tr, rec, _ = _drive(ecu_reacts=False)
    flood, restart = rig.fault_report(tr, FAULTS, rec, [])
    assert flood["detect_ms"] is None and flood["zero_v_ms"] is None and not flood["ok"]
    assert restart["left_active_ms"] is None and not restart["ok"]
