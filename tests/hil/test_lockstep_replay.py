"""Determinism: the session's clean lockstep drive (conftest `drive`), replayed into a fresh
virtual ECU paced by its answers (plant_sim.hil.lockstep_replay), gives back every ECU_ValveCmd and
ECU_Status bit for bit, with no period dropped."""
from conftest import ROOT, needs_vcan

from plant_sim.hil import lockstep_replay as replay

pytestmark = needs_vcan


def test_the_drive_replays_bit_identical(drive):
    run_dir = ROOT / "build" / "hil" / "test-drive"
    res = replay.run(run_dir / "trace.log", None, "vcan0", run_dir / "replay", replay.DEFAULT_TIMEOUT_S)
    print(replay.format_result(res))
    assert res.periods == drive["hil"]["node"]["samples"]
    assert res.drops == 0 and res.extra == 0
    assert res.compared["ECU_ValveCmd"] == res.periods
    assert res.identical == res.compared, res.first_mismatch
