"""Lockstep HIL drive (class C, 20 m/s, 5 s, seed parameters, make sim's road and sensor seed):
the firmware core over vcan reproduces the offline closed loop of `make sim`.

Tolerances (stated): the HIL loop differs from the offline golden model only by fixed-point
arithmetic and the supervisor's start-up (INIT, 20 ms qualification at 0 V before ACTIVE), so
  - RMS sprung acceleration, suspension travel, tyre deflection: within 2 % of offline;
  - sample-by-sample sprung acceleration error: RMS <= 5 % of the offline RMS;
  - force-tracking error (metrics.force_tracking, relative to the clipped reference), from the
    ECU's first ACTIVE step on: within 3 percentage points of offline; saturation share within
    3 points.
The lockstep plant waits up to 2 s of wall time per command (TCG hiccups of 240 ms were seen on a
loaded machine), so a slow machine never turns into a "silent ECU" here.
"""
import numpy as np
import pytest

from conftest import needs_vcan

from plant_sim.hil.targets import TARGETS

pytestmark = needs_vcan


def test_nothing_lost_that_the_trace_did_not_record(drive):
    cons = drive["hil"]["consistency"]
    bad = {k: v for k, v in cons.items() if isinstance(v, dict) and not v["ok"]}
    assert cons["all_ok"], bad


def test_ecu_answered_every_tick(drive):
    c = drive["hil"]["node"]
    assert c["silent_steps"] == 0 and c["rx_cmd_bad"] == 0 and c["rx_cmd_stale"] == 0
    assert c["rx_cmd"] == c["samples"]
    ecu = drive["hil"]["ecu"][0]
    assert ecu["rx_bad_crc"] == 0 and ecu["rx_bad_counter"] == 0 and ecu["rxq_ovfl_drops"] == 0
    assert ecu["final_state"] == "ACTIVE" and ecu["state_changes"] == 1   # INIT -> ACTIVE once


def test_reproduces_offline_closed_loop(drive):
    h = drive["runs"]["hil"]
    o = drive["runs"]["tdc_offline"]
    for k in ("rms_sprung_accel", "rms_susp_travel", "rms_tire_deflection"):
        assert h[k] == pytest.approx(o[k], rel=0.02), k
    cmp_ = drive["hil"]["offline_comparison"]
    assert cmp_["accel_error_rms_rel"] <= 0.05
    # from the first ACTIVE step on (the ECU's 20 ms INIT qualification has no offline counterpart)
    assert abs(cmp_["force_error_rel_from_active_hil"] - cmp_["force_error_rel_from_active_offline"]) <= 0.03
    assert abs(h["saturation_share"] - o["saturation_share"]) <= 0.03


def test_ride_not_worse_than_what_the_design_achieves_offline(drive):
    # The HIL loop must keep (within 2 points) the offline loop's acceleration change vs passive.
    rel = drive["relative_to_passive"]
    assert rel["hil"]["rms_sprung_accel"] <= rel["tdc_offline"]["rms_sprung_accel"] + 0.02


def test_bus_load_within_budget(drive):
    bus = drive["hil"]["bus"]
    assert bus["bus_load_pct_sim_time"] <= TARGETS.bus_load_pct_max
    assert bus["per_id"]["0x101"]["frames"] == drive["hil"]["node"]["samples"]


def test_status_frames_every_10_ms(drive):
    assert drive["hil"]["trace"]["per_id"]["0x300"] == int(np.ceil(drive["hil"]["node"]["samples"] / 10))
