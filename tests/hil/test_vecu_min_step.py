"""vecu's minimum step interval in real time (issue 14; firmware/port/linux/vecu.c VECU_MIN_STEP_US):
a sender at 5 kHz (the C frame source replaying a recording 5x fast, plant_sim.hil.replay) must not
drive the core faster than one step per half period. The early samples wait for the timer
(`early_deferred` in the stats file), and no step runs closer than the minimum to the one before,
in any path (vecu's own count of such steps, `early_steps`, on the clock it gives the core, and
the smallest interval, `min_step_gap_us`): a sample that completes just after a fallback timer
step waits too (until 2026-12-18 it ran at once, the documented exception `early_after_fallback`,
seen where the host stalls the ECU, i.e. the microVM), and every step goes through one gate that
holds back whatever is left (`early_waits`). The core's verdict agrees: no ECU_Status raises
ST_FltStepEarly. And a failed write of the stats file is a non-zero exit with a one-line error."""
import json
import os
import subprocess

import pytest

from conftest import needs_vcan, vecu_path, ROOT, IFACE

pytestmark = needs_vcan

IN_VM = bool(os.environ.get("HIL_IN_VM"))
RT_PRIO = 50 if os.geteuid() == 0 else 0
SPEED = 5.0             # 5 kHz: 5x the DBC's 1 kHz
SAMPLES = 1000          # 0.2 s at 5 kHz


def _recording(path):
    """A lockstep recording of SAMPLES samples at rest (PLANT_Chassis, PLANT_Actuator, RIG_Tick per
    sample, candump -L lines, encoded by the project's codec)."""
    from plant_sim.bus.codec import Codec
    from plant_sim.bus.trace import ID_TICK
    from plant_sim.physics.sensors import STRUT_SIGNALS
    codec = Codec()
    lines = []
    for k in range(SAMPLES):
        frames = codec.encode_sensor_frames([0.0] * len(STRUT_SIGNALS), k & 0xF) + [(ID_TICK, codec.encode_frame(
            "RIG_Tick", {"TICK_Index": k})[1])]
        lines += [f"({k * 1e-3 + 1e-6 * j:.6f}) {IFACE} {fid:03X}#{bytes(d).hex().upper()}"
                  for j, (fid, d) in enumerate(frames)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _replay_at(speed, name):
    from plant_sim.hil import replay as rp
    out = ROOT / "build" / "hil" / name
    out.mkdir(parents=True, exist_ok=True)
    r = rp.replay(_recording(out / "recording.log"), vecu_path(), out,
                  perturbation=rp.Perturbation(speed=speed), rt_prio=RT_PRIO)
    print("\n" + rp.format_summary(r))
    return r, out


@pytest.fixture(scope="module")
def fast_sender():
    r, out = _replay_at(SPEED, "test-min-step")
    ecu = json.loads((out / "ecu.json").read_text())
    print(f"min step: {ecu['early_deferred']} samples deferred, {ecu['early_steps']} steps closer than "
          f"the minimum ({ecu['early_waits']} held back by the gate), smallest interval "
          f"{ecu['min_step_gap_us']} us, {ecu['steps']} steps for {r['samples']} samples; "
          f"ST_FltStepEarly in {r['status']['step_early']} of {r['status']['frames']} ECU_Status")
    return r, ecu


def test_a_5khz_sender_is_deferred_to_the_minimum_interval(fast_sender):
    r, ecu = fast_sender
    assert r["samples"] == SAMPLES and r["source"]["send_errors"] == 0
    assert ecu["early_deferred"] > 0
    # no step closer than the minimum, in the microVM too (no exception any more)
    assert ecu["early_steps"] == 0 and ecu["min_step_gap_us"] >= 500, ecu
    # steps on data (sample-driven and deferred): at most one per half period over the replay,
    # +1 for the interval's ends
    wall_us = r["source"]["wall_s"] * 1e6
    assert ecu["sync_steps"] <= wall_us / 500 + 1, (ecu, wall_us)


def test_the_core_sees_no_early_step_unless_vecu_ran_one(fast_sender):
    r, ecu = fast_sender
    assert r["status"]["early_flag"] and r["status"]["frames"] > 0
    assert ecu["early_steps"] == 0 and r["status"]["step_early"] == 0, (ecu, r["status"])


# A late sender: one sample per 1.333 ms, each completing ~33 us after the fallback timer step
# (vecu re-arms it 1 ms + the 300 us grace after a step), the path of the old exception
SLOW = 0.75


def test_a_late_sample_after_a_fallback_step_waits_for_the_minimum_too():
    r, out = _replay_at(SLOW, "test-min-step-late")
    ecu = json.loads((out / "ecu.json").read_text())
    print(f"late sender: {ecu['timer_steps']} fallback steps, {ecu['early_deferred']} samples deferred, "
          f"{ecu['early_steps']} steps closer than the minimum, smallest interval "
          f"{ecu['min_step_gap_us']} us; ST_FltStepEarly in {r['status']['step_early']} ECU_Status")
    assert ecu["timer_steps"] > 0 and ecu["early_deferred"] > 0, ecu    # the path was taken
    assert ecu["early_steps"] == 0 and ecu["min_step_gap_us"] >= 500, ecu
    assert r["status"]["step_early"] == 0, r["status"]


def test_the_free_running_timer_never_steps_early_after_a_stall(tmp_path):
    """--free-run: a timerfd that woke late (the ECU stopped for 20 ms, three times) and then on
    schedule would step twice within half a period; rt_step's gate holds the second back."""
    import signal
    import time
    stats = tmp_path / "ecu.json"
    p = subprocess.Popen([vecu_path(), "-i", IFACE, "--realtime", "--free-run", "--duration", "0.5",
                          "-q", "--stats", stats], stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(3):
            time.sleep(0.1)
            p.send_signal(signal.SIGSTOP)
            time.sleep(0.0203)
            p.send_signal(signal.SIGCONT)
        assert p.wait(timeout=20) == 0, p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
    ecu = json.loads(stats.read_text())
    print(f"\nfree-run, 3 stalls: {ecu['steps']} steps, {ecu['early_waits']} held back by the gate, "
          f"{ecu['early_steps']} closer than the minimum, smallest interval {ecu['min_step_gap_us']} us")
    assert ecu["steps"] > 100 and ecu["early_steps"] == 0 and ecu["min_step_gap_us"] >= 500, ecu


def test_a_failed_stats_write_is_a_nonzero_exit_with_one_line():
    p = subprocess.run([vecu_path(), "-i", IFACE, "--realtime", "--duration", "0.05", "-q",
                        "--stats", "/dev/full"], capture_output=True, text=True, timeout=20)
    assert p.returncode != 0
    lines = [ln for ln in p.stderr.strip().splitlines() if "--stats" in ln]
    assert len(lines) == 1 and "/dev/full: write failed" in lines[0], p.stderr
