"""Strut-sensor faults over vcan (issue 17): one lockstep drive with scenarios.STRUT_FAULTS. The
plant node's StrutSensors make one part stuck, drifting, dropped out or saturated; the ECU's
sensor monitor (firmware/core/sens.c in ecu_step) must, within the supervisor's bounds with the
monitor's latency in place of the RX timeout (plant_sim.hil.rig EXPECT, strut_faults):
  detect   the flag of the channel's side (CHS_SENSOR: body accelerometer, height sensor;
           ACT_SENSOR: wheel accelerometer, chamber pressures) in an ECU_Status, ST_SensMon the
           fault's reason
  passive  CMD_StrutActive = 0 from the step of the verdict
  0 V      CMD_Voltage held at 0 (FAILSAFE) after the ramp
and stay there (latched) until the ECU restarts (the kill_ecu after each fault), then qualify
again. The trace shows the faulty readings and the reason in every ECU_Status from the verdict on.
"""
import pytest

import scenarios
from conftest import needs_vcan, ROOT

pytestmark = needs_vcan

STRUT = [i for i, f in enumerate(scenarios.STRUT_FAULTS) if f["kind"].startswith("strut_")]
IDS = [f"{scenarios.STRUT_FAULTS[i]['kind']}-{scenarios.STRUT_FAULTS[i]['channel']}" for i in STRUT]


@pytest.fixture(scope="module")
def trace_frames(strut_fault_drive):
    from plant_sim.bus import trace
    from plant_sim.bus.codec import Codec
    tr = trace.read(ROOT / "build" / "hil" / "test-strut-faults" / "trace.log")
    return tr, trace.sim_step_tags(tr), Codec()


@pytest.mark.parametrize("i", STRUT, ids=IDS)
def test_detected_for_its_reason_and_safe_within_bounds(strut_fault_drive, i):
    from plant_sim.hil.rig import FLAG
    from plant_sim.hil import strut_faults
    r = strut_fault_drive["hil"]["faults"][i]
    f = scenarios.STRUT_FAULTS[i]
    assert r["kind"] == f["kind"]
    assert r["expected_flags"] == FLAG[strut_faults.CHANNEL_FLAG[f["channel"]]]
    assert r["sens_mon"] == r["expected_sens_mon"], r
    assert r["detect_ms"] is not None and r["detect_ms"] <= r["bounds_ms"]["detect"], r
    assert r["passive_ms"] is not None and r["passive_ms"] <= r["bounds_ms"]["passive"], r
    assert r["zero_v_ms"] is not None and r["zero_v_ms"] <= r["bounds_ms"]["zero_v"], r
    assert r["strut_closed_in_safe_state"] == 0, r
    assert r["ok"], r


@pytest.mark.parametrize("i", STRUT, ids=IDS)
def test_latched_until_the_restart(strut_fault_drive, i):
    """ACTIVE again only after the next kill_ecu restarted the ECU (the fault's readings are
    healthy from its end on, the verdict stays); the last fault: FAILSAFE to the drive's end."""
    faults = strut_fault_drive["hil"]["faults"]
    r = faults[i]
    if i + 1 == len(faults):
        assert r["recover_ms"] is None, r
    else:
        k = faults[i + 1]
        assert k["kind"] == "kill_ecu" and k["ok"], k
        assert r["recover_ms"] is not None and r["end_ms"] + r["recover_ms"] >= k["end_ms"], (r, k)


@pytest.mark.parametrize("i", STRUT, ids=IDS)
def test_trace_shows_the_fault_and_the_reason(trace_frames, strut_fault_drive, i):
    from plant_sim.hil import strut_faults
    tr, tags, codec = trace_frames
    f = scenarios.STRUT_FAULTS[i]
    r = strut_fault_drive["hil"]["faults"][i]
    ks, ke = int(f["start"] * 1000), int(f["end"] * 1000)
    frame, sig = {"body_accel": ("PLANT_Chassis", "CHS_BodyAccel"), "wheel_accel": ("PLANT_Chassis", "CHS_WheelAccel"),
                  "height": ("PLANT_Chassis", "CHS_Travel"), "pressure_a": ("PLANT_Actuator", "ACT_PressureA"),
                  "pressure_b": ("PLANT_Actuator", "ACT_PressureB")}[f["channel"]]
    fid = codec.db.get_message_by_name(frame).frame_id
    # sensor frames of sample k carry the tag k-1 (they precede RIG_Tick k)
    chs = [codec.decode_frame(fr.id, fr.data) for fr, k in zip(tr.frames, tags)
           if fr.id == fid and ks <= k < ke - 1 and codec.frame_ok(fr.id, fr.data)]
    # a pressure's drift shows in the pair's sum (a symmetric valve's is the supply, whatever the
    # load: the ECU's safe state changes the load, not the sum)
    drift_sum = f["kind"] == "strut_drift" and frame == "PLANT_Actuator"
    vals = [float(d["ACT_PressureA"]) + float(d["ACT_PressureB"]) if drift_sum else float(d[sig]) for d in chs]
    assert len(vals) > 100
    mode = f["kind"][len(strut_faults.PREFIX):]
    if mode in ("stuck", "dropout", "saturated"):
        assert len(set(vals[1:])) == 1, sorted(set(vals))[:5]        # one constant reading
    else:   # drift: the reading's mean moves by the rate over the window
        n = len(vals) // 4
        rate = abs(f.get("rate") or load_bias(f["channel"]))
        assert (sum(vals[-n:]) - sum(vals[:n])) / n > 0.5 * rate * (ke - ks) / 1000.0
    k_det = ks + r["detect_ms"]
    end = (scenarios.STRUT_FAULTS[i + 1]["start"] * 1000) if i + 1 < len(scenarios.STRUT_FAULTS) else 1e9
    st = [(k, codec.decode_frame(fr.id, fr.data)) for fr, k in zip(tr.frames, tags)
          if fr.id == 0x300 and codec.frame_ok(fr.id, fr.data)]
    before = [int(d["ST_SensMon"]) for k, d in st if ks - 200 <= k < ks]
    during = [(strut_faults.SENS_MON[int(d["ST_SensMon"])], int(d["ST_State"])) for k, d in st if k_det <= k < end]
    assert before and not any(before)
    assert during and {m for m, _ in during} == {r["expected_sens_mon"]}
    assert all(s != 1 for _, s in during)          # never ACTIVE (1) while latched


def load_bias(channel):
    from conftest import PARAMS
    from plant_sim.physics.params import load_params
    from plant_sim.physics.sensors import strut_part
    return getattr(load_params(PARAMS).strut_sensors, strut_part(channel) + "_bias")
