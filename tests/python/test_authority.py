"""The `authority` parameter set (docs/actuator-authority.md): Table 1's valve with a piston sized
for the LQR demand. What it changes, and that the committed 1 kHz TDC loop meets its force
tracking and ride targets on it (short drive here; the 10 s figures are in the doc)."""
import warnings

import pytest

from plant_sim.control import design
from plant_sim.sim import closed_loop as sim
from plant_sim.physics.params import load_params
from plant_sim.physics.roads import from_spec


def test_differs_from_low_leak_only_in_piston_area():
    low, auth = load_params("low_leak"), load_params("authority")
    assert auth.vehicle == low.vehicle and auth.sensors == low.sensors
    diff = {k for k in vars(low.actuator) if getattr(low.actuator, k) != getattr(auth.actuator, k)}
    assert diff == {"Ap"}
    assert auth.actuator.Ap == 2.5e-4
    seed = load_params("seed")
    assert auth.vehicle == seed.vehicle     # Table 1 quarter car, kt as printed


def test_force_range_covers_the_lqr_demand():
    p = load_params("authority")
    act = p.actuator
    assert act.Ap * act.p_relief >= 2.5 * 1.92e3     # peak ideal-LQR demand on the make-sim drive
    cfg = design.controller_config(p)
    assert cfg["force_limit_N"] > 1.2e3               # the design's +/-F_lim (static gain x v_max)


@pytest.fixture(scope="module")
def drive():
    p = load_params("authority")
    road = from_spec("iso8608:C:20:4:1")
    cfg = design.controller_config(p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mets = {run: sim.run_metrics(p, sim.closed_loop(p, road, run, None if run == "passive" else cfg))
                for run in ("passive", "lqr_ideal", "tdc")}
    return mets


def test_tdc_tracks_within_ten_percent_without_valve_saturation(drive):
    m = drive["tdc"]
    # error over the periods where the reference was reachable (the tracking figure)
    assert m["rms_force_error_reachable_rel"] <= 0.10
    assert m["valve_saturation_share"] <= 0.01
    assert m["reference_unreachable_share"] <= 0.01


def test_tdc_keeps_ninety_percent_of_the_ideal_lqr_reduction(drive):
    pas = drive["passive"]["rms_sprung_accel"]
    red_ideal = 1.0 - drive["lqr_ideal"]["rms_sprung_accel"] / pas
    red_tdc = 1.0 - drive["tdc"]["rms_sprung_accel"] / pas
    assert red_ideal >= 0.15
    assert red_tdc >= 0.90 * red_ideal


def test_scorecard_verdict_on_authority(drive):
    """The whole outcome, as make sim prints it: accel <= passive, tyre <= +15 %, >= 90 % of the
    ideal LQR's reduction (plant_sim/sim/ride_targets.toml)."""
    from plant_sim.sim import scorecard
    card = scorecard.scorecard("authority", drive)
    assert card["outcome"]["met"], scorecard.outcome_line(card)
