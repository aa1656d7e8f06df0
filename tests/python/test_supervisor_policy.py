"""The core's timing has one owner, plant_sim/control/tuning/supervisor.toml: the compiled core
(through plant_sim.control.fxcore) times out, qualifies and ramps as that file and the DBC's cycle
times say, so the HIL bounds derived from them (plant_sim.hil.bounds) are the core's."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from plant_sim.control import supervisor
from plant_sim.control.fxcore import FxCore
from plant_sim.hil import bounds
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant
from plant_sim.physics.roads import iso8608
from plant_sim.physics.sensors import StrutSensors

SUP = supervisor.load()
STEP_S = bounds.STEP_MS / 1000.0


def drive_then_drop(last_frame_k: int, steps: int) -> tuple[list[str], list[float]]:
    """The seed core on a rough road with valid frames up to step last_frame_k, then none."""
    p = load_params("seed")
    core, plant, sens = FxCore("seed", "tdc"), Plant(p), StrutSensors(p, seed=4)
    road = iso8608("D", 20, steps * STEP_S, seed=6)
    states, volts = [], []
    for k in range(steps):
        if k <= last_frame_k:
            _, u = core.step(sens.measure(plant))
        else:
            core.tick(k * 1000)
            u = core.valve_V
        states.append(core.state)
        volts.append(u)
        plant.step(u, road.zr_dot[k])
    return states, volts


def test_the_core_qualifies_times_out_and_ramps_as_the_data_file_says() -> None:
    last = 300
    states, volts = drive_then_drop(last, 400)
    first_active = states.index("ACTIVE")
    assert first_active == round(SUP.qual_s / STEP_S)
    left = next(k for k in range(last, len(states)) if states[k] != "ACTIVE")
    # the first step whose newest frame is older than the timeout
    assert left - last == math.floor(bounds.TIMEOUT_MS / bounds.STEP_MS) + 1
    ramp_V = SUP.ramp_V_per_s * STEP_S
    tail = [abs(v) for v in volts[left - 1:]]
    assert tail[0] > 2 * ramp_V, "the drive must leave the valve off 0 V for the ramp to show"
    steps = [a - b for a, b in zip(tail, tail[1:]) if a > 0.0]
    assert steps and all(s == pytest.approx(min(ramp_V, a), abs=1.5e-3) for s, a in zip(steps, tail))
    assert states[-1] == "FAILSAFE" and volts[-1] == 0.0


def test_a_bad_policy_names_the_file_and_the_key(tmp_path: Path) -> None:
    text = supervisor.SUPERVISOR_TOML.read_text()
    bad = tmp_path / "supervisor.toml"
    bad.write_text(text.replace("share_clear = 0.2", "share_clear = 0.5"))
    with pytest.raises(supervisor.SupervisorError, match=r"supervisor.toml: bad value .*share_clear 0.5"):
        supervisor.load(bad)
    bad.write_text(text.replace("tally_trip = 4", ""))
    with pytest.raises(supervisor.SupervisorError, match="missing key 'tally_trip'"):
        supervisor.load(bad)


def test_the_generated_policy_is_the_data_file() -> None:
    h = supervisor.render_rx_policy(SUP)
    assert f"#define RX_TALLY_TRIP        ({SUP.rx.tally_trip}U)" in h
    assert f"({round(SUP.rx.share_trip * supervisor.SHARE_FULL)}U)" in h
    assert bounds.BOUND_E2E_TALLY_RECOVER_MS == SUP.rx.tally_trip * bounds.STEP_MS + bounds.BOUND_RECOVER_MS
