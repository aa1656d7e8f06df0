"""plant_sim.control.weight_study without drives: the study file, the scoring, the front."""
import pytest

from plant_sim.control import weight_study as W


def test_study_file_names_disjoint_tune_and_report_seeds():
    st = W.load_study()
    tune, rep, prev = (set(st.seeds[k]) for k in ("tune", "report", "previous"))
    assert tune and rep and not (tune & rep) and not (prev & rep)
    assert len(st.roads("report")) == len(st.classes) * len(st.speeds) * len(rep)
    assert st.accel_change_max == pytest.approx(-0.15) and st.tyre_change_max == pytest.approx(0.15)


def test_score_counts_misses_per_limit():
    st = W.load_study()
    per = {"iso8608:A:10:10:11": dict(accel_change=-0.20, tyre_change=0.05),
           "iso8608:D:10:10:11": dict(accel_change=-0.10, tyre_change=0.20)}
    s = W.score(st, (1, 1, 1, 1), [0, 0, 0, 0], per)
    assert s["misses_accel"] == ["iso8608:D:10:10:11"] and s["misses_tyre"] == ["iso8608:D:10:10:11"]
    assert s["worst_tyre_change"] == pytest.approx(0.20) and not s["met"]
    assert s["by_class_speed"]["A:10"]["worst_accel_change"] == pytest.approx(-0.20)


def test_front_drops_dominated_sets():
    ws = [dict(rho=[1], worst_tyre_change=0.10, mean_accel_change=-0.15),
          dict(rho=[2], worst_tyre_change=0.12, mean_accel_change=-0.14),   # dominated by [1]
          dict(rho=[3], worst_tyre_change=0.20, mean_accel_change=-0.20)]
    assert [w["rho"] for w in W.front(ws)] == [[1], [3]]


def test_bad_study_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[target]\naccel_change_max = -0.15\n")
    with pytest.raises(W.StudyError, match="tyre_change_max|roads"):
        W.load_study(f)
