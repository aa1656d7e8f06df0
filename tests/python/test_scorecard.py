"""Ride-first scorecard (plant_sim.sim.scorecard): verdicts per role, the outcome line, the
three force-tracking numbers (plant_sim.sim.metrics.force_tracking)."""
import math

import numpy as np
import pytest

from plant_sim.physics.params import load_params
from plant_sim.control import sizing
from plant_sim.sim import metrics, scorecard


def _m(accel, tyre, travel=0.009, aw=None, **kw):
    return dict(rms_sprung_accel=accel, rms_wk_accel=aw if aw is not None else 0.6 * accel,
                rms_tire_deflection=tyre, rms_susp_travel=travel, **kw)


PAS = _m(3.25, 3.3e-3)
IDEAL = _m(2.70, 3.75e-3)          # -16.9 %, +13.6 %


def test_ideal_met_cannot_hide_a_worse_shipped_controller():
    """The low_leak case: the ideal LQR meets its pair beside TDC +64 % accel."""
    card = scorecard.scorecard("low_leak", {"passive": PAS, "lqr_ideal": IDEAL,
                                            "tdc": _m(1.64 * 3.25, 0.82 * 3.3e-3)})
    assert card["runs"]["lqr_ideal"]["verdict"]["met"]
    assert not card["runs"]["tdc"]["verdict"]["met"]
    assert card["outcome"]["runs"] == ["tdc"] and not card["outcome"]["met"]
    text = scorecard.format_card(card)
    first = text.splitlines()[0]
    assert first.startswith("RIDE OUTCOME [low_leak]: NOT met") and "+64.0 %" in first


def test_controller_rule_and_authority_share():
    t = scorecard.default_targets()
    ok = _m(3.25 * 0.99, 3.3e-3 * 1.149)
    assert scorecard.scorecard("seed", {"passive": PAS, "tdc": ok})["outcome"]["met"]
    assert not scorecard.scorecard("seed", {"passive": PAS, "tdc": _m(3.25 * 1.001, 3.3e-3)})["outcome"]["met"]
    assert not scorecard.scorecard("seed", {"passive": PAS, "tdc": _m(3.0, 3.3e-3 * 1.151)})["outcome"]["met"]
    # authority: also >= 90 % of the ideal LQR's accel reduction (ideal: -16.9 %)
    red = 1.0 - IDEAL["rms_sprung_accel"] / PAS["rms_sprung_accel"]
    keep = lambda share: _m(3.25 * (1 - share * red), 3.5e-3)
    assert t.authority_retained_min == pytest.approx(0.90)
    assert scorecard.scorecard("authority", {"passive": PAS, "lqr_ideal": IDEAL, "tdc": keep(0.91)})["outcome"]["met"]
    card = scorecard.scorecard("authority", {"passive": PAS, "lqr_ideal": IDEAL, "tdc": keep(0.85)})
    assert not card["outcome"]["met"]
    assert card["runs"]["tdc"]["accel_reduction_retained"] == pytest.approx(0.85)
    # without the ideal run the share cannot be computed: not met (never assumed)
    assert not scorecard.scorecard("authority", {"passive": PAS, "tdc": keep(0.99)})["outcome"]["met"]


def test_failsafe_band_and_outcome_needs_both():
    good, bad = _m(3.25 * 1.09, 3.3e-3 * 0.91), _m(3.25 * 1.23, 3.3e-3 * 0.85)
    tdc = _m(3.2, 3.3e-3)
    c = scorecard.scorecard("seed", {"passive": PAS, "tdc": tdc, "failsafe": good})
    assert c["outcome"]["runs"] == ["tdc", "failsafe"] and c["outcome"]["met"]
    c = scorecard.scorecard("seed", {"passive": PAS, "tdc": tdc, "failsafe": bad})
    assert c["runs"]["failsafe"]["verdict"]["role"] == "failsafe" and not c["outcome"]["met"]


def test_not_judged_without_passive_or_with_a_diverged_run():
    c = scorecard.scorecard("seed", {"tdc": _m(3.0, 3e-3)})
    assert not c["outcome"]["met"] and "NOT judged" in scorecard.outcome_line(c)
    c = scorecard.scorecard("seed", {"passive": PAS, "tdc": _m(math.inf, math.inf)})
    assert not c["outcome"]["met"]


def test_targets_file_errors_name_the_key(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text("[roles]\nreference='passive'\n")
    with pytest.raises(scorecard.ScorecardError, match="ideal|controller"):
        scorecard.load_targets(p)


def test_tracking_three_numbers():
    """reachable error = RMS of F(k+1) - r(k) over periods with r(k) inside the band; share of
    the others; unclipped error over all."""
    act = load_params("seed").actuator
    r = np.array([100.0, 5000.0, -200.0, 50.0])
    F = np.array([0.0, 90.0, 600.0, -150.0, 40.0])
    lo, hi = metrics.reachable_force(act, F[:4], np.zeros(4))
    reach = (r >= lo) & (r <= hi)
    assert reach.sum() == 3                       # the 5 kN step is out of the seed actuator's reach
    m = metrics.force_tracking(act, r, F, np.zeros(5))
    assert m["rms_force_error_reachable"] == pytest.approx(metrics.rms((F[1:] - r)[reach]))
    assert m["reference_unreachable_share"] == pytest.approx(0.25)
    assert m["rms_force_error_unclipped"] == pytest.approx(metrics.rms(F[1:] - r))
    card = scorecard.scorecard("seed", {"passive": PAS, "tdc": dict(_m(3.2, 3.3e-3), **m)})
    assert card["runs"]["tdc"]["tracking"]["rms_force_error_reachable"] == pytest.approx(m["rms_force_error_reachable"])
    assert "rms_force_error" not in card["runs"]["tdc"]["tracking"]   # the clipped figure is not shown


def test_passive_verdict_needs_a_passive_road_the_passive_path_and_the_bypass_bound():
    """A controller run above the passive car is "passive" (counted apart, never "met") only on a
    road of the set's [passive.roads], ridden >= 95 % passive, within the open bypass's bound."""
    t = scorecard.default_targets()
    road = "iso8608:C:20:10:11"
    assert "C:20" in t.passive_roads["seed"]
    bound = sizing.check(load_params("seed"), road)["passive_path"]["accel_change"]
    assert 0.0 < bound < 0.01                       # 15 N s/m beside bs = 3000: a few tenths of a %
    near = _m(3.25 * (1.0 + 0.5 * bound), 3.3e-3, strut_passive_share=0.99)
    card = scorecard.scorecard("seed", {"passive": PAS, "tdc": near}, road=road)
    v = card["runs"]["tdc"]["verdict"]
    assert not v["met"] and v["passive"] and not card["outcome"]["met"] and card["outcome"]["passive"]
    assert scorecard.outcome_line(card).startswith("RIDE OUTCOME [seed]: passive")
    above = _m(3.25 * (1.0 + 1.5 * bound), 3.3e-3, strut_passive_share=0.99)
    active = dict(near, strut_passive_share=0.90)
    for pset, run, rd in (("seed", above, road), ("seed", active, road), ("seed", near, None),
                          ("seed", near, "iso8608:A:20:10:11"), ("authority", near, road)):
        v = scorecard.scorecard(pset, {"passive": PAS, "tdc": run}, road=rd)["runs"]["tdc"]["verdict"]
        assert not v["met"] and not v["passive"], (pset, rd)
    # a met run stays met, with no passive checks
    v = scorecard.scorecard("seed", {"passive": PAS, "tdc": _m(3.2, 3.3e-3, strut_passive_share=1.0)},
                            road=road)["runs"]["tdc"]["verdict"]
    assert v["met"] and not v["passive"] and "passive_checks" not in v
