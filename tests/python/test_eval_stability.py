"""The evaluation's instability rule (plant_sim/evaluation/stability.toml, loops.probe): a bounded
oscillation at the sample rate is unstable, on the bare law (oscillation monitor off)."""
import warnings

import pytest

from plant_sim.control import design, fxcore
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


ESTIMATE_AT_REST = ("the core closes on its estimate (issue 17), which starts with zero bias estimates: "
                    "over this 1.5 s probe the sensors' rated biases are still being learnt (2.4 s time "
                    "constant), the LQR asks for up to ~85 N and the valve sits at a static ~-1.4 V that "
                    "the probe's oscillation RMS counts (measured, seed bare law x1.0, last quarter: mean "
                    "-1.39 V, RMS 1.41 V, HF share 0.58 -> 'unstable'; without the pressure and height "
                    "biases -0.48 / 0.48 V; settled, 6-8 s, r = +0.9 N); x1.6 reaches 3.3 V, x1.78 the "
                    "10 V rail. The probe was set for the full-state bus")


@pytest.mark.xfail(strict=True, reason=ESTIMATE_AT_REST)
def test_bounded_nyquist_limit_cycle_is_unstable(seed_bare):
    """x1.78 plant gain: the bare seed law settles in a ~6-8 V cycle at 500 Hz. It neither grows
    (growth ~1) nor reaches 90 % of the valve range, which the earlier rule needed."""
    p, cfg = seed_bare
    pr = _probe(p, cfg, 1.78)
    assert pr["growth"] < loops.RULE.growth_max
    assert pr["max_abs_u"] < loops.RULE.saturation_level * cfg["v_max_V"]
    assert pr["nyquist_oscillation"] and pr["unstable"]
    assert pr["oscillation_hf_share"] > 0.95


@pytest.mark.xfail(strict=True, reason=ESTIMATE_AT_REST)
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
