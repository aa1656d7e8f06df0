"""Sizing check before the drive (plant_sim.control.sizing) against time-domain drives
(plant_sim.sim.closed_loop: LQR through the TDC force loop, golden model, hydraulic plant).

Stated tolerance: the predicted share of periods with the valve at its stop is within 8 points
(absolute) of the drive's on these roads. Measured when written (5 s, road seed 11, untuned; LQR
weights rho3 1.3e6): seed A:20 1.6/1.7 %, B:20 23.0/22.3 %, C:10 15.5/18.0 %, C:20 54.8/48.4 %;
low_leak A:20 0.0/0.0 %, C:10 3.3/2.3 %; authority C:20 0.0/0.0 %, C:30 0.3/0.0 % (predicted /
measured). Outside the linear model's reach and NOT in the tolerance: low_leak on C at 20-30 m/s
and D (predicted 36-65 %, measured 21-44 %: the saturated low-leak strut is a stiff oil spring that
cuts the piston velocity the model assumes) - the prediction errs on the side of "cannot deliver"
there.
"""
import dataclasses
import math
import warnings

import pytest

from plant_sim.control import design, sizing
from plant_sim.control.golden import GoldenController
from plant_sim.physics import actuator as A
from plant_sim.physics.params import load_params
from plant_sim.physics.roads import from_spec
from plant_sim.sim import closed_loop as sim, scorecard

TOL = 0.08
CASES = [("seed", "A:20"), ("seed", "B:20"), ("seed", "C:10"), ("seed", "C:20"),
         ("low_leak", "A:20"), ("low_leak", "C:10"), ("authority", "C:20"), ("authority", "C:30")]


def _drive(p, spec, runs=("tdc",)):
    # the force loop asked to deliver (what the sizing predicts): the shipped scheduler would
    # take the strut passive exactly where the valve cannot deliver
    cfg = dict(design.controller_config(p), sched_enabled=False)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for run in runs:
            ctl = GoldenController(dict(cfg, mode="tdc")) if run == "tdc" else None
            res = sim.closed_loop(p, from_spec(spec), "sizing_tdc" if run == "tdc" else run,
                                  None if run == "passive" else cfg, controller=ctl)
            out[run] = sim.run_metrics(p, res)
    return out


@pytest.mark.parametrize("pset, road", CASES)
def test_predicted_saturation_share_matches_the_drive(pset, road):
    p = load_params(pset)
    spec = f"iso8608:{road}:5:11"
    r = sizing.check(p, spec)
    meas = _drive(p, spec)["tdc"]["valve_saturation_share"]
    assert abs(r["predicted_saturation_share"] - meas) <= TOL, (r["predicted_saturation_share"], meas)


def test_capacity_law_is_the_orifice_at_full_opening():
    act = load_params("seed").actuator
    q0 = A.valve_flow_capacity(act)
    assert q0 == pytest.approx(act.kq * act.ksv * act.ka * act.v_max * math.sqrt(act.Ps / (act.Ps - act.P0)))
    assert A.valve_flow_capacity(act, act.P0) == pytest.approx(act.kq * act.ksv * act.ka * act.v_max)
    assert A.valve_flow_capacity(act, 10 * act.Ps) == A.valve_flow_capacity(act, act.p_relief)


def test_verdicts_of_the_three_sets():
    """Table 1's valve cannot pass the LQR's flow on class C at 20 m/s; the authority set can."""
    spec = "iso8608:C:20:10:1"
    seed, ll, au = (sizing.check(load_params(s), spec) for s in ("seed", "low_leak", "authority"))
    assert not seed["can_deliver"] and not ll["can_deliver"] and au["can_deliver"]
    # seed: also force-limited (+-684 N against an LQR demand of ~500 N RMS)
    assert seed["predicted_force_limit_share"] > 0.1
    # the flow demand with the leakage is well above the piston flow on seed, not on low_leak
    assert seed["rms_flow_demand_m3ps"] > 1.4 * seed["rms_piston_flow_m3ps"]
    assert ll["rms_flow_demand_m3ps"] == pytest.approx(ll["rms_piston_flow_m3ps"], rel=0.05)


def test_suggested_valve_meets_the_ride_target_in_a_drive():
    """seed with the valve capacity the check asks for (kq x valve_factor_needed): the drive's
    valve saturation is within the target and the shipped law's ride verdict is met."""
    p = load_params("seed")
    spec = "iso8608:C:20:10:11"
    f = sizing.check(p, spec)["valve_factor_needed"]
    assert f is not None and 2.0 < f < 10.0
    p2 = dataclasses.replace(p, actuator=dataclasses.replace(p.actuator, kq=p.actuator.kq * f))
    assert sizing.check(p2, spec)["can_deliver"]
    mets = _drive(p2, spec, runs=("passive", "lqr_ideal", "tdc"))
    assert mets["tdc"]["valve_saturation_share"] <= sizing.load_config().max_saturation_share
    assert scorecard.scorecard("seed", mets)["runs"]["tdc"]["verdict"]["met"]


def test_errors():
    with pytest.raises(sizing.SizingError, match="ISO 8608"):
        sizing.parse_road("bump:0.05:2:10:3")
    with pytest.raises(sizing.SizingError, match="speed"):
        sizing.parse_road("iso8608:C:x:10")
    assert sizing.main(["--params", "seed", "--road", "white:1:1"]) == 2


def test_config_range_is_two_numbers(tmp_path):
    # a bisection bracket / scan range of three numbers is a bad value, not silently [lo, hi, ...]
    text = sizing.SIZING_FILE.read_text().replace("valve_factor_range = [0.01, 1000.0]",
                                                  "valve_factor_range = [0.01, 1000.0, 5.0]")
    bad = tmp_path / "sizing.toml"
    bad.write_text(text)
    with pytest.raises(sizing.SizingError, match="bad value"):
        sizing.load_config(bad)
    assert sizing.load_config().valve_factor_range == (0.01, 1000.0)


@pytest.mark.parametrize("pset", ["seed", "authority"])
def test_passive_path_bound_matches_the_open_bypass_drive(pset):
    """The open bypass's bound (linear passive car with bs + Ap^2 kas/(L+Lb)) against the safe-state
    drive (bypass open, valve 0 V from t = 0) on a road where the tyre keeps contact (class A):
    within 0.01 point of accel (measured when written, 10 s seed 11: seed / authority A 20 m/s
    +0.270 / +0.271 % for a bound of +0.270 %; on B-C the drive's lift-off adds 0.02-0.05 point,
    so there the bound is the stricter side)."""
    p = load_params(pset)
    spec = "iso8608:A:20:10:11"
    r = sizing.check(p, spec)["passive_path"]
    assert r["bypass_damping_Nspm"] == pytest.approx(A.open_bypass_damping(p.actuator, p.bypass))
    m = _drive(p, spec, runs=("passive", "failsafe"))
    meas = m["failsafe"]["rms_sprung_accel"] / m["passive"]["rms_sprung_accel"] - 1.0
    assert 0.0 < r["accel_change"] and abs(r["accel_change"] - meas) <= 1e-4, (r["accel_change"], meas)
