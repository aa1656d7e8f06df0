"""Real time, verified (issue 16): a recorded lockstep run's plant frames replayed at 1 kHz by the
C frame source (firmware/port/linux/tools/frame_source.c) into `vecu --realtime`
(plant_sim.hil.replay), inside the microVM or natively (docs/hil.md "Real time without a Python
plant").

Nominal replay of scenarios.RT_RECORD_S s: the ECU steps on every sample, missed deadlines (its
own counter and on the bus) and sensor->command latency within LIMITS (NATIVE_TARGETS on a vcan
kernel, VM_LIMITS inside the TCG microVM), and every command equal to the recording's up to the
first departure from lockstep's step pattern. Perturbed replays (scenarios.RT_PERTURBATIONS): the
supervisor's timing against the lockstep campaign's bounds (plant_sim.hil.rig BOUND_*) plus the
ECU's own scheduling latency measured in the same replay (sensor->command p99; natively <= 200 us,
so the lockstep bounds themselves).
"""
import json
import os

import pytest

import scenarios
from conftest import needs_vcan, vecu_path, PARAMS, ROOT

pytestmark = needs_vcan

IN_VM = bool(os.environ.get("HIL_IN_VM"))
# SCHED_FIFO for the ECU and the source where we may (root: always inside the microVM)
RT_PRIO = 50 if os.geteuid() == 0 else 0
# Native targets (issue 16; 10 s here, `make hil-rt HIL_RT_S=60` for the 60 s figure).
NATIVE_TARGETS = dict(missed_share=0.0, bus_missed_share=0.0, p50_us=200.0, p99_us=200.0,
                      sync_share=0.99, fast_sync_share=0.95)
# The TCG microVM, measured in 7 nominal 10 s replays on this 2-core host shared with other jobs
# (load 2-7, docs/hil.md): ECU missed 8.1-21.9 % of its steps, the bus 6.9-17.1 % of the command
# periods, sensor->command p50 312-612 us at load 2-5 and 4.4-6.8 ms at load 7, p99 5.1-15.6 ms (the
# emulated CPU is stalled for milliseconds whenever the host runs something else), every sample
# but 6 stepped on data. The latency follows the host's load (p50 0.31 ms at load 2, 6.8 ms
# at load 7, when the source itself woke 5.3 ms late in the median): it is reported in the VM and
# asserted natively, as are the absence of a timeout below 3.5 ms and the 32 ms recovery (the VM's
# stalls restart the qualification). The VM limits catch a broken path (an ECU that stops stepping
# or does not step on the data, a source that cannot send, commands that differ from the
# recording's while the timing allows the comparison), not a slow host.
# Steps on the samples' data: since vecu keeps two sample-driven steps >= half a period apart (a
# sender faster than 1 kHz must not drive the core faster, issue 14), the bursts the VM's stalls
# make (the source catching up: samples microseconds apart) are deferred to the timerfd: measured
# 92.1 % of the 10,000 samples stepped on their data (73 % with the STM32's 0.8 ms limit), 1.25 kHz
# source the same order, at host load ~5 (four engineers and a VM on 2 cores). 0.5 still catches an
# ECU that does not step on the data (~0).
VM_LIMITS = dict(missed_share=0.35, bus_missed_share=0.30, p50_us=None, p99_us=None,
                 sync_share=0.5, fast_sync_share=0.5)
LIMITS = VM_LIMITS if IN_VM else NATIVE_TARGETS


@pytest.fixture(scope="session")
def recording():
    from plant_sim.hil import rig
    name = "test-rt-recording"
    rig.run(params=PARAMS, road=scenarios.ROAD, vecu=vecu_path(), name=name, analysis=False,
            duration=scenarios.RT_RECORD_S, progress_s=2.0, latest=False)
    return ROOT / "build" / "hil" / name / "trace.log"


def _replay(recording, name, duration=None, **pert):
    from plant_sim.hil import replay as rp
    r = rp.replay(recording, vecu_path(), ROOT / "build" / "hil" / name, duration=duration,
                  perturbation=rp.Perturbation(**pert), rt_prio=RT_PRIO)
    print("\n" + rp.format_summary(r))
    return r


@pytest.fixture(scope="session")
def nominal(recording):
    return _replay(recording, "test-rt-nominal")


@pytest.fixture(scope="session", params=sorted(scenarios.RT_PERTURBATIONS))
def perturbed(request, recording):
    kind = request.param
    return kind, _replay(recording, f"test-rt-{kind}", duration=scenarios.RT_PERTURB_S,
                         **scenarios.RT_PERTURBATIONS[kind])


def _every_sample_reached_the_ecu(r):
    n = r["samples"]
    assert r["source"]["send_errors"] == 0 and r["source"]["log_full"] == 0
    assert r["ecu"]["rx_accepted"] == 2 * n and r["ecu"]["rxq_ovfl_drops"] == 0 and r["ecu"]["tx_errors"] == 0


def test_nominal_replay_keeps_1khz(nominal):
    e, b, n = nominal["ecu"], nominal["bus"], nominal["samples"]
    assert n == int(scenarios.RT_RECORD_S * 1000)
    _every_sample_reached_the_ecu(nominal)
    assert e["sync_steps"] >= LIMITS["sync_share"] * n, e     # a step on (nearly) every sample's data
    assert e["missed_deadlines"] <= LIMITS["missed_share"] * e["steps"], nominal
    assert b["cmd_missed_deadlines_on_bus"] <= LIMITS["bus_missed_share"] * b["cmd_frames"], nominal
    for q in ("p50", "p99"):
        if LIMITS[f"{q}_us"] is not None:
            assert b[f"sensor_to_cmd_us_{q}"] <= LIMITS[f"{q}_us"], nominal


def test_nominal_commands_equal_the_recording_where_timing_allows(nominal):
    c = nominal["commands"]
    assert c["differ_before_departure"] == 0, c
    assert c["timing_departure"] > 0, c     # the INIT steps at least, in the VM too


# vecu --realtime's fallback timer without data: last step + 1 ms + its default --grace-us 300
FALLBACK_GRACE_MS = 0.3


def _bounds(r):
    from plant_sim.hil import bounds, rig
    lat = r["bus"]["sensor_to_cmd_us_p99"] / 1e3   # the ECU's own scheduling latency, ms
    # once the source has stopped, the ramp's steps run on the fallback timer, each STEP_MS +
    # the grace apart instead of lockstep's STEP_MS (a 10 V ramp: 50 steps, 65 ms instead of 50)
    ramp_late = bounds.RAMP_MS / bounds.STEP_MS * FALLBACK_GRACE_MS
    return (rig.BOUND_DETECT_MS + lat, rig.BOUND_PASSIVE_MS + lat,
            rig.BOUND_ZERO_V_MS + ramp_late + lat, rig.BOUND_RECOVER_MS + lat)


def _steps_bound(bound_ms):
    """A millisecond bound (counted from the first sample missed) in the ECU's steps after its
    answer to the last sample, one period earlier (replay.supervisor_timing's *_steps)."""
    from plant_sim.hil import bounds
    return (bound_ms + bounds.STEP_MS) / bounds.STEP_MS


def test_perturbed_source(perturbed):
    """stop: timeout flag, strut passive, 0 V, FAILSAFE within the lockstep bounds; a 20 ms hold:
    timeout, strut passive, then (natively) ACTIVE again within the lockstep bound; a 2 ms hold (below the 3.5 ms RX timeout): the ECU
    keeps stepping on its timer through it (and natively raises no timeout); 25 % fast: the ECU
    follows the source, a step per sample, and no step is early (ST_FltStepEarly stays clear); the ECU stopped for 20 ms: STEP_LATE in its next ECU_Status."""
    kind, r = perturbed
    _every_sample_reached_the_ecu(r)
    detect, passive, zero_v, recover = _bounds(r)
    i = r.get("interruption")
    if kind in ("stop", "gap_20ms"):
        # strut passive and the ramp to 0 V in the ECU's steps and, natively, in wall time: in
        # the VM the guest's stalls stretch the fallback timer's steps (official CI 2026-12-18:
        # 0 V 79.8 ms against 78.1, the ECU 708 deadlines missed, one 14.7 ms late)
        from plant_sim.hil import rig
        # natively the ECU is ACTIVE when the stream stops; in the VM its own stalls may have
        # timed it out before (docs/hil.md), and then the steps below come for free
        print(f"\n{kind}: strut active before the interruption: {i['strut_active_before']}")
        if not IN_VM:
            assert i["strut_active_before"], i
        assert i["detect_ms"] is not None and i["detect_ms"] <= detect, i
        assert i["passive_steps"] is not None and i["passive_steps"] <= _steps_bound(rig.BOUND_PASSIVE_MS), i
        if not IN_VM:
            assert i["passive_ms"] is not None and i["passive_ms"] <= passive, i
        if kind == "stop":
            assert i["zero_v_steps"] is not None and i["zero_v_steps"] <= _steps_bound(rig.BOUND_ZERO_V_MS), i
            if not IN_VM:
                assert i["zero_v_ms"] is not None and i["zero_v_ms"] <= zero_v, i
            assert i["failsafe_ms"] is not None, i
        else:
            if not IN_VM:       # in the VM the guest's stalls keep restarting the qualification
                assert i["recover_ms"] is not None and i["recover_ms"] <= recover, i
    elif kind == "gap_2ms":
        from plant_sim.hil import bounds
        grace_ms = bounds.STEP_MS + FALLBACK_GRACE_MS + r["bus"]["sensor_to_cmd_us_p99"] / 1e3
        assert i["cmd_period_us_max_during"] is None or i["cmd_period_us_max_during"] / 1e3 <= grace_ms, i
        assert r["ecu"]["timer_steps"] > 0
        if not IN_VM:
            assert i["detect_ms"] is None and i["passive_ms"] is None, i
    elif kind == "ecu_paused_20ms":
        # as a gap in lockstep's ticks: the first ECU_Status after the ECU is back carries
        # STEP_LATE, and the ECU counted the deadlines it missed
        p = r["ecu_pause"]
        assert p["silent_ms"] >= 15.0, p
        assert p["step_late_after"], p
        assert r["ecu"]["missed_deadlines"] >= 1, r["ecu"]
    elif kind == "fast_25pct":
        e = r["ecu"]
        assert e["sync_steps"] >= LIMITS["fast_sync_share"] * r["samples"], e
        # 800 us apart is 0.8 periods: not early by the DBC's ST_FltStepEarly (< 0.5 periods, the
        # port's minimum step interval failed), and vecu's gate keeps bursts from the VM's stalls
        # at least half a period apart, so neither the port nor the core sees an early step
        port = json.loads((ROOT / "build" / "hil" / f"test-rt-{kind}" / "ecu.json").read_text())
        assert port["early_steps"] == 0 and port["min_step_gap_us"] >= 500, port
        assert r["status"]["early_flag"] and r["status"]["step_early"] == 0, r["status"]
