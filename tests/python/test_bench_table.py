"""make bench's table: every figure with a target prints its verdict; a failed script its reason."""
import pytest

from plant_sim.evaluation import bench

OK = {
    "plant": dict(status="ok", plant_cpu_s=0.12, baseline_cpu_s=30.0, speedup=250.0, real_time_factor=83.0),
    "step": dict(status="ok", fixed_mean=1500.0, double_mean=1400.0, fixed_max=2600, double_max=2400),
    "hil": dict(status="ok", lockstep_sim_s=10.0, lockstep_wall_s=40.0, lockstep_target="wall <= 3x sim (TCG)",
                lockstep_met=False, in_vm=True, realtime_ecu_missed_deadlines=0,
                realtime_sensor_to_cmd_us_p99=800.0, realtime_duration_s=3.0, realtime_targets="0 missed",
                realtime_met=True),
    "workers": dict(status="ok", w1_cases_per_s=1.0, w2_cases_per_s=1.7, load_before=0.4, load_after=1.9),
    "evaluation": dict(status="ok", form="full", runtime_s=670.0, cases=200, sets=["seed", "low_leak"]),
}


def test_every_target_line_has_its_verdict():
    tg = bench.load_targets()
    lines = bench.table(OK, tg).splitlines()[3:]
    by = {ln.split("  ")[0].strip(): ln for ln in lines}
    assert " met " in by["plant: 10 s drive, CPU"]             # 83x >= 50x
    assert " met " in by["control step, instructions mean"]     # 1500 <= 2000
    assert "NOT met" in by["HIL lockstep sim-time/wall-time"]   # hil_bench.py's own verdict
    assert " met " in by["HIL real time"]
    assert "NOT met" in by["eval sweep cases/s, 2 vs 1 workers"]  # 1.7x < 1.8x
    assert "no target" in by["evaluation, last make report"]
    assert not any("issue" in ln for ln in lines)


def test_a_failed_script_prints_its_reason_not_a_number():
    res = dict(OK, step=dict(status="failed", reason="exit 1: valgrind not found"))
    line = [ln for ln in bench.table(res).splitlines() if ln.startswith("fixed vs double step")][0]
    assert "FAILED: exit 1: valgrind not found" in line


def test_targets_file_errors_name_the_key(tmp_path):
    bad = tmp_path / "t.toml"
    bad.write_text("[plant]\nreal_time_factor_min = 50.0\n[step]\n[workers]\nspeedup_min = 1.8\n")
    with pytest.raises(bench.BenchError, match="fixed_mean_instructions_max"):
        bench.load_targets(bad)
