"""Determinism: the drive `make hil` makes (its road, 10 s; conftest `make_hil_drive`), replayed
into a fresh virtual ECU paced by its answers (plant_sim.hil.lockstep_replay), gives back every
ECU_ValveCmd and ECU_Status bit for bit, with no period dropped."""
from conftest import ROOT, needs_vcan

from plant_sim.hil import lockstep_replay as replay
from plant_sim.hil import rig
from plant_sim.physics import roads

pytestmark = needs_vcan


def test_the_make_hil_drive_replays_bit_identical(make_hil_drive):
    run_dir = ROOT / "build" / "hil" / "test-make-hil"
    res = replay.run(run_dir / "trace.log", None, "vcan0", run_dir / "replay", replay.DEFAULT_TIMEOUT_S)
    print(replay.format_result(res))
    assert make_hil_drive["hil"]["node"]["samples"] == len(roads.from_spec(rig.DEFAULT_ROAD).t)
    assert res.periods == make_hil_drive["hil"]["node"]["samples"]
    assert res.drops == 0 and res.extra == 0
    assert res.compared["ECU_ValveCmd"] == res.periods
    assert res.identical == res.compared, res.first_mismatch
