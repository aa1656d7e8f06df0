"""The evaluation's own results (make report-ci writes them first and points EVAL_RESULTS here).

What is asserted is what the evaluation shows holds; the issue's targets that do not hold are
recorded in results.json["targets"] and reported, not asserted (docs/evaluation.md)."""
import json
import math
import os
from pathlib import Path

import pytest

from plant_sim.evaluation import report
from plant_sim.sim import scorecard

RESULTS = Path(os.environ.get("EVAL_RESULTS", "build/report-ci/results.json"))
LOOPS = ("tdc", "open_loop", "pi")

pytestmark = pytest.mark.skipif(not RESULTS.exists() and "EVAL_RESULTS" not in os.environ,
                                reason="no evaluation results (run make report-ci)")


@pytest.fixture(scope="module")
def res():
    return json.loads(RESULTS.read_text())


def test_shape(res):
    assert set(res["sets"]) >= {"seed"}
    for pset, r in res["sets"].items():
        for key in ("pi_tuning", "nominal", "sweep", "limits", "boundary", "roads", "controller"):
            assert key in r, (pset, key)
        assert set(r["nominal"]["runs"]) >= {"passive", "lqr_ideal", *LOOPS}
        assert len(r["sweep"]["cases"]) == res["options"]["cases"]
        for c in r["sweep"]["cases"]:
            assert set(c["loops"]) >= set(LOOPS)
            for m in c["loops"].values():
                assert "rms_force_error" in m and "unstable" in m and "saturation_share" in m
                assert "rms_force_error_reachable" in m and "reference_unreachable_share" in m
        roads = r["roads"]
        assert any(s.startswith("bump") for s in roads) and any(s.startswith("pothole") for s in roads)
    for f in res["figures"]:
        assert (RESULTS.parent / f).stat().st_size > 10_000
    assert (RESULTS.parent / "report.md").exists()


def test_nominal_loops_are_stable_and_the_ideal_lqr_improves_comfort(res):
    for pset, r in res["sets"].items():
        runs = r["nominal"]["runs"]
        for loop in LOOPS + ("tdc_loop",):
            assert not runs[loop]["unstable"], (pset, loop)
            assert runs[loop]["rms_force_error"] is not None and math.isfinite(runs[loop]["rms_force_error"])
            assert math.isfinite(runs[loop]["rms_force_error_reachable"])
        assert runs["lqr_ideal"]["rms_wk_accel"] < runs["passive"]["rms_wk_accel"]


LOW_LEAK_ESTIMATED_LOOP = ("the core closes on its estimate (issue 17); the probe now starts from a settled "
                           "estimate (loops.estimator_settle_s) and seed holds (make report-ci: boundary "
                           "1.645 vs formula 1.677, -1.9 %; fp 0), but on low_leak the estimated-state loop "
                           "is genuinely less stable than the written condition on B_hat: boundary 1.535 vs "
                           "2.093 (-26.7 %), one case predicted stable and probed unstable. Not the probe: "
                           "the float golden models at rest, bare law, 11 s, low_leak: full-state tdc "
                           "stable at x1.5-2.0 (0.13-0.40 V RMS), estimated lqg unstable from x1.6 (10 V "
                           "rail). The condition does not model the loop through the estimator")


# the written condition's claims per set: they hold on seed; on low_leak not (LOW_LEAK_ESTIMATED_LOOP)
CONDITION_SETS = ("seed", pytest.param("low_leak", marks=pytest.mark.xfail(strict=True,
                                                                         reason=LOW_LEAK_ESTIMATED_LOOP)))


def _set(res, pset):
    if pset not in res["sets"]:
        pytest.skip(f"{pset} not evaluated")
    return res["sets"][pset]


@pytest.mark.parametrize("pset", CONDITION_SETS)
def test_no_tdc_instability_inside_the_declared_range_and_every_one_predicted(res, pset):
    st = _set(res, pset)["sweep"]["stats"]
    # the written condition's own scope: declared gamma range, no extra delay
    assert st["tdc"]["inside_declared_range_no_extra_delay"]["unstable"] == 0, pset
    # nothing the (delay-extended) root test calls stable went unstable on the real core
    assert st["tdc_prediction_vs_probe"]["fp"] == 0, pset


def test_no_probe_lost_its_loop_to_the_sensor_monitor(res):
    # a probe whose ECU went passive on a sensor verdict measures the passive car, which reads as
    # "stable" (it did so on every case while the pressure sum was judged against the nominal supply)
    for pset, r in res["sets"].items():
        for c in r["sweep"]["cases"]:
            assert isinstance(c["loops"]["tdc"]["probe_bare"]["sensor_fault"], bool)   # the core's probe records it
            for loop, m in c["loops"].items():
                for probe in ("probe", "probe_bare"):
                    assert (m.get(probe) or {}).get("sensor_fault") is not True, (pset, c["case"]["index"], loop, probe)


@pytest.mark.parametrize("pset", CONDITION_SETS)
def test_measured_boundary_matches_the_condition_on_b_hat(res, pset):
    r = _set(res, pset)
    b = r["boundary"]["flow_gain_factor_d0"]
    assert b["measured"] is not None, pset
    assert abs(b["rel_diff"]) <= 0.10, (pset, b)
    ph = r["boundary"].get("phi_hat", 1.0)
    assert b["kappa_critical"] == pytest.approx(2.0 * (1 + b["phi_at_formula"]) / (2 * ph + 1), rel=1e-3)


def test_tdc_beats_the_open_loop_where_the_actuator_has_authority(res):
    if "low_leak" not in res["sets"]:
        pytest.skip("low_leak not evaluated")
    st = res["sets"]["low_leak"]["sweep"]["stats"]
    sub = "inside_declared_range_no_extra_delay"
    assert st["tdc"][sub]["p95"] < 0.5 * st["open_loop"][sub]["p95"]
    nom = res["sets"]["low_leak"]["nominal"]["runs"]
    # the force loop alone: the shipped controller rides passive where the valve cannot deliver
    assert nom["tdc_loop"]["rms_force_error_reachable"] < nom["open_loop"]["rms_force_error_reachable"]


def test_pi_was_tuned_inside_its_margins(res):
    for pset, r in res["sets"].items():
        t = r["pi_tuning"]
        assert t["gm_db"] >= 6.0 - 1e-9 and t["pm_deg"] >= 45.0 - 1e-9, pset
        assert all(math.hypot(*p) < 1.0 for p in t["poles"]), pset


def test_targets_are_recorded(res):
    for pset, t in res["targets"].items():
        for subset in ("all", "inside_declared_range", "inside_declared_range_no_extra_delay", "robust_all"):
            for k in ("p95_le_2x_nominal", "p95_le_half_open_loop", "p95_lt_pi"):
                assert isinstance(t[subset][k], bool)


def test_the_robust_variant_satisfies_the_condition_over_the_whole_box(res):
    # its FORCE loop is inside the bound everywhere; whether the whole closed loop (LQR through a
    # slower force loop) stays stable is measured and reported, not assumed
    for pset, r in res["sets"].items():
        assert r["robust_variant"]["box_margin"] < 1.0
        assert isinstance(r["sweep"]["stats"]["tdc_robust"]["all"]["unstable"], int)


def test_docs_blocks_are_rewritten_from_the_results(res, tmp_path):
    from plant_sim.evaluation import report
    doc = tmp_path / "doc.md"
    tag = "(python -m plant_sim.evaluation --rerender --doc)"
    doc.write_text(f"intro\n<!-- summary:begin {tag} -->\nold\n<!-- summary:end -->\nmiddle\n"
                   f"<!-- results:begin {tag} -->\nold\n<!-- results:end -->\nend\n")
    report.write_doc(res, doc)
    text = doc.read_text()
    assert "\nold\n" not in text and text.startswith("intro\n") and text.endswith("end\n")
    for pset in res["sets"]:
        assert f"| {pset} |" in text
        # ride against the passive car comes first in both blocks
        assert text.index(f"**{pset}**") < text.index(f"| {pset} |")
    assert "clipped to the reachable band" not in text
    (tmp_path / "plain.md").write_text("no markers\n")
    with pytest.raises(report.DocError, match="results:begin"):
        report.write_doc(res, tmp_path / "plain.md")


def test_rerender_cli_gives_a_one_line_error(res, tmp_path, capsys):
    """A --doc without generated blocks: the CLI says so in one line (exit 2), naming the file and
    the valid blocks; the library raised report.DocError."""
    from plant_sim.evaluation import run
    (tmp_path / "results.json").write_text(json.dumps(res))
    plain = tmp_path / "plain.md"
    plain.write_text("no markers\n")
    assert run.main(["--rerender", "--out", str(tmp_path), "--doc", str(plain)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(plain) in err and "summary:begin" in err
    assert plain.read_text() == "no markers\n"


def test_report_cards_score_the_passive_path(res):
    # the cards of make report take the road and the shipped run's passive share, as make sim's and
    # make hil's do: a passive-list road ridden on the open bypass reads "passive", not NOT met
    n_passive = 0
    for pset, r in res["sets"].items():
        for spec, runs in r["roads"].items():
            share = runs["tdc"]["strut_passive_share"]
            assert 0.0 <= share <= 1.0, (pset, spec)
            v = scorecard.scorecard(pset, runs, road=spec)["runs"]["tdc"]["verdict"]
            if v["passive"]:
                assert not v["met"] and share >= 0.95, (pset, spec, share)
        ok, passive, n, bad = report.ride_outcomes(pset, r)
        assert ok + passive + len(bad) == n
        n_passive += passive
    assert n_passive > 0      # the CI form's D 20 m/s drive is on seed's and low_leak's passive lists
