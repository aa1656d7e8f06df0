"""The evaluation's instability rule (plant_sim/evaluation/stability.toml, loops.probe): a bounded
oscillation at the sample rate is unstable, on the bare law (oscillation monitor off)."""
import warnings

import pytest

from plant_sim.control import design, fxcore
from plant_sim.control.estimator import estimator_design, time_constants
from plant_sim.evaluation import loops, uncertainty as U, variants
from plant_sim.physics.params import load_params


@pytest.fixture(scope="module")
def seed_bare():
    fxcore.build(variants.bare("seed"))
    p = load_params("seed")
    return p, design.controller_config(p)


def _probe(p, cfg, f):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return loops.probe(U.perturb(p, dict(U.NOMINAL, flow_gain_factor=f)), "tdc", cfg,
                           variant="seed--bare", duration=1.5)


NOISE_NEAR_ONSET = ("the core closes on its estimate (issue 17); the probe starts after the estimator has "
                    "settled (loops.estimator_settle_s), but the estimated-state loop's own onset is lower "
                    "and its noise response near it larger than on the full-state bus: measured, seed bare "
                    "law, settled, last quarter: x1.0 0.215 V, x1.5 0.40 V, x1.6 0.78 V, x1.63 1.00 V RMS "
                    "about the mean, unstable from x1.65 (formula x1.677). x1.6 is 2.5 % below that onset, "
                    "where the rule's factor-2 separation (stability.toml) no longer holds")


def test_bounded_nyquist_limit_cycle_is_unstable(seed_bare):
    """A plant gain just beyond the onset: the bare seed law settles in a bounded cycle at 500 Hz.
    It neither grows (growth ~1) nor reaches 90 % of the valve range, which the earlier rule
    needed. On the estimated-state core (issue 17) the onset is at x1.64-1.65 and the cycle
    reaches the 10 V rail from x1.7 on (on the full-state bus: 6-8 V at x1.78); x1.66: 7.0 V
    peak, 3.7 V RMS, measured."""
    p, cfg = seed_bare
    pr = _probe(p, cfg, 1.66)
    assert pr["growth"] < loops.RULE.growth_max
    assert pr["max_abs_u"] < loops.RULE.saturation_level * cfg["v_max_V"]
    assert pr["nyquist_oscillation"] and pr["unstable"]
    assert pr["oscillation_hf_share"] > 0.95


def test_the_probe_starts_from_a_settled_estimate(seed_bare):
    """At the nominal plant the probe's window is after the estimator's start-up: the static
    command the LQR holds against the unlearnt biases (mean -1.39 V over the last quarter of the
    first 1.5 s; settled -0.22 V, measured) is gone."""
    p, cfg = seed_bare
    pr = _probe(p, cfg, 1.0)
    assert pr["settle_s"] == pytest.approx(
        loops.RULE.settle_time_constants * time_constants(estimator_design(p))[0])
    assert not pr["unstable"]
    assert abs(pr["mean_u_V"]) < 0.5 * loops.RULE.oscillation_rms_min * cfg["v_max_V"], pr


@pytest.mark.xfail(strict=True, reason=NOISE_NEAR_ONSET)
def test_noise_response_is_not_an_oscillation(seed_bare):
    """The nominal plant and a plant below the written condition's bound (x1.6 < x1.677)."""
    p, cfg = seed_bare
    for f in (1.0, 1.6):
        pr = _probe(p, cfg, f)
        assert not pr["unstable"], (f, pr)
        assert pr["oscillation_rms_V"] < 0.5 * loops.RULE.oscillation_rms_min * cfg["v_max_V"], (f, pr)


def test_rule_file_errors_name_the_key(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[probe]\ngrowth_max = 4.0\n")
    with pytest.raises(loops.StabilityRuleError, match="saturation_level|road"):
        loops.load_stability_rule(f)
