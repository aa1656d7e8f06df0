"""Fault injection over vcan (one lockstep drive with every fault of scenarios.FAULTS).

For each fault the ECU must (stated bounds, ms of simulated time, from firmware/core: RX timeout
3.5 ms, ECU_Status every 10 ms, fail-safe ramp 10 V at 0.2 V/step = 50 ms, qualification 20 ms):
  detect   the expected fault flag in an ECU_Status           <= 15.5 ms after the fault starts
  0 V      CMD_Voltage held at 0 (FAILSAFE)                  <= 55.5 ms after the fault starts
  recover  ST_State ACTIVE again                             <= 32 ms after the fault clears
Tolerated by design (no 0 V, ECU stays ACTIVE): single lost frames (counter gap, reported as
COUNTER_GAP) and a babbling node on a foreign ID (the kernel acceptance filter drops it). ECU
process killed: the plant notices the silence at once and drives passively (0 V); the restarted
ECU qualifies and is ACTIVE again <= 92 ms after the restart (qualification + start-up).
And the trace shows each fault.
"""
import numpy as np
import pytest

import scenarios
from conftest import needs_vcan, ROOT

pytestmark = needs_vcan

IDS = [f"{f['kind']}-{f.get('target', 'both')}" for f in scenarios.FAULTS]


@pytest.fixture(scope="module")
def trace_tags(fault_drive):
    from plant_sim.bus import trace
    tr = trace.read(ROOT / "build" / "hil" / "test-faults" / "trace.log")
    return tr, trace.sim_step_tags(tr)


@pytest.mark.parametrize("i", range(len(scenarios.FAULTS)), ids=IDS)
def test_fault_detected_reported_failsafe_and_recovered(fault_drive, i):
    r = fault_drive["hil"]["faults"][i]
    assert r["kind"] == scenarios.FAULTS[i]["kind"]
    assert r["ok"], r


@pytest.mark.parametrize("i", range(len(scenarios.FAULTS)), ids=IDS)
def test_trace_shows_the_fault(trace_tags, i):
    tr, tags = trace_tags
    f = scenarios.FAULTS[i]
    ks, ke = int(f["start"] * 1000), int(f["end"] * 1000)
    # sensor frames of sample k carry the tag k-1 (they precede RIG_Tick k)
    win = [fr for fr, k in zip(tr.frames, tags) if ks - 1 <= k < ke - 1]
    chs = [fr for fr in win if fr.id == 0x101]
    act = [fr for fr in win if fr.id == 0x102]
    from plant_sim.bus.codec import crc8_j1850
    kind = f["kind"]
    if kind == "drop":
        assert 0 < len(chs) < (ke - ks) and len(act) == ke - ks
    elif kind == "burst":
        assert not chs and not act
    elif kind == "crc":
        assert chs and all(crc8_j1850(fr.data[1:], 0x101) != fr.data[0] for fr in chs)
    elif kind == "freeze":
        assert len({fr.data[1] & 0xF for fr in act}) == 1 and len(act) == ke - ks
    elif kind == "range":
        assert chs and all(fr.data[2:4] == b"\xff\x7f" for fr in chs)
    elif kind == "sensor":
        frames = chs if f["target"] == "chassis" else act
        assert frames and all(fr.data[1] & 0x10 for fr in frames)
    elif kind == "dlc":
        assert act and all(len(fr.data) == 5 for fr in act)
    elif kind == "babble":
        assert sum(1 for fr in tr.frames if fr.id == 0x050) > 50
    elif kind == "kill_ecu":
        cmds = [k for fr, k in zip(tr.frames, tags) if fr.id == 0x080 and ks + 5 <= k < ke]
        assert not cmds


def test_babble_never_reached_the_ecu(fault_drive):
    # kernel acceptance filters from the RX table: the ECU saw no foreign frame at all
    for e in fault_drive["hil"]["ecu"]:
        assert e.get("rx_ignored", 0) == 0 and e.get("rxq_ovfl_drops", 0) == 0


def test_fault_run_trace_consistent(fault_drive):
    cons = fault_drive["hil"]["consistency"]
    bad = {k: v for k, v in cons.items() if isinstance(v, dict) and not v["ok"]}
    assert cons["all_ok"], bad
    # every frame the injection dropped is missing from the trace, and counted
    c = fault_drive["hil"]["node"]
    assert c["dropped_by_fault"] > 0
    assert c["sent_chs"] + c["sent_act"] + c["dropped_by_fault"] == 2 * c["samples"]


def test_plant_said_ecu_silent_and_back(fault_drive):
    ev = [e["event"] for e in fault_drive["hil"]["events"]]
    assert "ecu_silent" in ev and "ecu_back" in ev
