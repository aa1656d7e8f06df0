"""vecu's minimum step interval in real time (issue 14; firmware/port/linux/vecu.c VECU_MIN_STEP_US):
a sender at 5 kHz (the C frame source replaying a recording 5x fast, plant_sim.hil.replay) must not
drive the core faster than one step per half period. The early samples wait for the timer
(`early_deferred` in the stats file), and no step runs closer than the minimum to the one before
(vecu's own count of such steps, `early_steps`, on the clock it gives the core), except the
documented one: a sample that completes just after a fallback timer step (that step had no data)
runs at once (`early_after_fallback`; only where the host stalls the ECU, i.e. the microVM). The
core's verdict agrees: no ECU_Status raises ST_FltStepEarly unless such a step happened. And a
failed write of the stats file is a non-zero exit with a one-line error."""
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
    codec = Codec()
    lines = []
    for k in range(SAMPLES):
        frames = codec.encode_sensor_frames([0.0] * 5, k & 0xF) + [(ID_TICK, codec.encode_frame(
            "RIG_Tick", {"TICK_Index": k})[1])]
        lines += [f"({k * 1e-3 + 1e-6 * j:.6f}) {IFACE} {fid:03X}#{bytes(d).hex().upper()}"
                  for j, (fid, d) in enumerate(frames)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def fast_sender():
    from plant_sim.hil import replay as rp
    out = ROOT / "build" / "hil" / "test-min-step"
    out.mkdir(parents=True, exist_ok=True)
    r = rp.replay(_recording(out / "recording.log"), vecu_path(), out,
                  perturbation=rp.Perturbation(speed=SPEED), rt_prio=RT_PRIO)
    print("\n" + rp.format_summary(r))
    ecu = json.loads((out / "ecu.json").read_text())
    print(f"min step: {ecu['early_deferred']} samples deferred, {ecu['early_steps']} steps closer than "
          f"the minimum ({ecu['early_after_fallback']} after a fallback timer step), smallest interval "
          f"{ecu['min_step_gap_us']} us, {ecu['steps']} steps for {r['samples']} samples; "
          f"ST_FltStepEarly in {r['status']['step_early']} of {r['status']['frames']} ECU_Status")
    return r, ecu


def test_a_5khz_sender_is_deferred_to_the_minimum_interval(fast_sender):
    r, ecu = fast_sender
    assert r["samples"] == SAMPLES and r["source"]["send_errors"] == 0
    assert ecu["early_deferred"] > 0
    # every step closer than the minimum is the documented late-sample exception; natively none
    assert ecu["early_steps"] == ecu["early_after_fallback"], ecu
    if not IN_VM:
        assert ecu["early_steps"] == 0 and ecu["min_step_gap_us"] >= 500, ecu
    # steps on data (sample-driven and deferred): at most one per half period over the replay,
    # +1 for the interval's ends, + the documented exceptions
    wall_us = r["source"]["wall_s"] * 1e6
    assert ecu["sync_steps"] <= wall_us / 500 + 1 + ecu["early_after_fallback"], (ecu, wall_us)


def test_the_core_sees_no_early_step_unless_vecu_ran_one(fast_sender):
    r, ecu = fast_sender
    assert r["status"]["early_flag"] and r["status"]["frames"] > 0
    if ecu["early_steps"] == 0:
        assert r["status"]["step_early"] == 0, r["status"]
    else:
        assert r["status"]["step_early"] > 0, r["status"]


def test_a_failed_stats_write_is_a_nonzero_exit_with_one_line():
    p = subprocess.run([vecu_path(), "-i", IFACE, "--realtime", "--duration", "0.05", "-q",
                        "--stats", "/dev/full"], capture_output=True, text=True, timeout=20)
    assert p.returncode != 0
    lines = [ln for ln in p.stderr.strip().splitlines() if "--stats" in ln]
    assert len(lines) == 1 and "/dev/full: write failed" in lines[0], p.stderr
