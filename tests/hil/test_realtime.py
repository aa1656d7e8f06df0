"""Real time, verified (issue 16): a recorded lockstep run's plant frames replayed at 1 kHz by the
C frame source (firmware/port/linux/tools/frame_source.c) into `vecu --realtime`
(plant_sim.hil.replay), inside the microVM or natively.

Nominal replay of scenarios.RT_RECORD_S: missed deadlines (ECU counter and bus), sensor->command
latency and command-period jitter within VM_LIMITS inside the TCG microVM and NATIVE_TARGETS on
a native vcan kernel, and the ECU's commands equal to the recording's while it steps once per
sample. Perturbed replays (scenarios.RT_PERTURBATIONS): the supervisor's timing in real time
against the lockstep campaign's bounds (plant_sim.hil.rig BOUND_*).
"""
import os

import pytest

import scenarios
from conftest import needs_vcan, vecu_path, ROOT

pytestmark = needs_vcan

IN_VM = bool(os.environ.get("HIL_IN_VM"))
# SCHED_FIFO for the ECU and the source where we may (root: always inside the microVM)
RT_PRIO = 50 if os.geteuid() == 0 else 0
# Native targets (issue 16): 0 missed over 60 s, p99 <= 200 us. The microVM's limits are measured
# (docs/hil.md "Real time in the microVM"): TCG runs the guest's timer and the CAN delivery ~50x
# slower and shares 2 host cores, so they are what the emulated machine holds with a margin.
NATIVE_TARGETS = dict(ecu_missed=0, bus_missed=0, p99_us=200.0, p99_period_us=1200.0, equal_share=1.0)
VM_LIMITS = dict(ecu_missed=0, bus_missed=0, p99_us=1000.0, p99_period_us=1500.0, equal_share=0.99)
LIMITS = VM_LIMITS if IN_VM else NATIVE_TARGETS


@pytest.fixture(scope="session")
def recording():
    from plant_sim.hil import rig
    name = "test-rt-recording"
    rig.run(params="seed", road=scenarios.ROAD, vecu=vecu_path("seed"), name=name, analysis=False,
            duration=scenarios.RT_RECORD_S, progress_s=2.0, latest=False)
    return ROOT / "build" / "hil" / name / "trace.log"


def _replay(recording, name, duration=None, **pert):
    from plant_sim.hil import replay as rp
    r = rp.replay(recording, vecu_path("seed"), ROOT / "build" / "hil" / name, duration=duration,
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


def test_nominal_replay_keeps_1khz(nominal):
    e, b = nominal["ecu"], nominal["bus"]
    assert nominal["samples"] == int(scenarios.RT_RECORD_S * 1000)
    assert nominal["source"]["send_errors"] == 0 and nominal["source"]["log_full"] == 0
    assert e["missed_deadlines"] <= LIMITS["ecu_missed"], nominal
    assert b["cmd_missed_deadlines_on_bus"] <= LIMITS["bus_missed"], nominal
    assert b["sensor_to_cmd_us_p99"] <= LIMITS["p99_us"], nominal
    assert b["cmd_period_us_p99"] <= LIMITS["p99_period_us"], nominal
    assert e["rxq_ovfl_drops"] == 0 and e["tx_errors"] == 0


def test_nominal_commands_equal_the_recording(nominal):
    c = nominal["commands"]
    assert c["equal_share"] >= LIMITS["equal_share"], c


def _bounds():
    from plant_sim.hil import rig
    return rig.BOUND_DETECT_MS, rig.BOUND_PASSIVE_MS, rig.BOUND_ZERO_V_MS, rig.BOUND_RECOVER_MS


def test_perturbed_source(perturbed):
    """Stopped or held beyond the RX timeout: timeout flag, strut passive, 0 V within the lockstep
    bounds (and ACTIVE again after a gap); held below it: no timeout, the ECU steps on its timer
    and stays ACTIVE; fast: the ECU follows the source (a step per sample, no STEP_LATE)."""
    kind, r = perturbed
    detect, passive, zero_v, recover = _bounds()
    i = r.get("interruption")
    if kind in ("stop", "gap_20ms"):
        assert i["detect_ms"] is not None and i["detect_ms"] <= detect, i
        assert i["passive_ms"] is not None and i["passive_ms"] <= passive, i
        if kind == "stop":
            assert i["zero_v_ms"] is not None and i["zero_v_ms"] <= zero_v, i
            assert i["failsafe_ms"] is not None, i
        else:
            assert i["recover_ms"] is not None and i["recover_ms"] <= recover, i
    elif kind == "gap_2ms":
        assert i["detect_ms"] is None and i["passive_ms"] is None, i   # no timeout, strut stays active
        assert r["ecu"]["timer_steps"] > 0
        assert "DEGRADED" not in r["status"]["states"] and "FAILSAFE" not in r["status"]["states"]
    elif kind == "fast_25pct":
        e = r["ecu"]
        # the ECU steps on every sample of the faster stream: nothing in the core flags an early
        # step yet (ST_FltStepEarly would); if the DBC has the flag, it must be raised here
        assert e["sync_steps"] >= 0.95 * r["samples"], e
        if r["status"]["early_flag"]:
            assert r["status"]["step_early"] > 0, r["status"]
