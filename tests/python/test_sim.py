"""Offline closed loop (plant_sim.sim): metrics.json shape, LQR target, force-tracking metric."""
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from plant_sim.control import design
from plant_sim.sim import metrics
from plant_sim.sim import closed_loop as sim
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant

ROOT = Path(__file__).resolve().parents[2]
KEYS = ("rms_sprung_accel", "rms_susp_travel", "rms_tire_deflection", "rms_force_error",
        "saturation_share")


def test_short_sim_cli_writes_metrics(tmp_path):
    out = tmp_path / "sim"
    r = subprocess.run([sys.executable, "-m", "plant_sim.sim", "--params", "seed", "--out", str(out),
                        "--road", "iso8608:C:20:1:1", "--no-plots", "--quiet"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads((out / "metrics.json").read_text())
    assert d["params"] == "seed" and "spec" in d["road"]
    assert set(d["runs"]) == {"passive", "lqr_ideal", "open_loop", "tdc", "failsafe"}
    for run, m in d["runs"].items():
        for k in KEYS:
            assert k in m
            if not (run in ("passive", "failsafe") and k == "rms_force_error"):
                assert isinstance(m[k], float) and np.isfinite(m[k])
    assert "tdc" in r.stdout and "RIDE OUTCOME" in r.stdout and "LQR target" not in r.stdout
    # the ride comes first: the outcome line (the shipped controller's verdict) opens the table
    lines = r.stdout.splitlines()
    assert lines[1].startswith("RIDE OUTCOME make sim [seed]: ")
    card = d["scorecard"]
    assert card["outcome"]["runs"][0] == "tdc"
    for run in ("lqr_ideal", "open_loop", "tdc"):
        assert set(card["runs"][run]["ride"]) >= {"rms_sprung_accel", "rms_wk_accel",
                                                  "rms_tire_deflection", "rms_susp_travel"}
    for k in ("rms_force_error_reachable", "reference_unreachable_share", "rms_force_error_unclipped"):
        assert np.isfinite(d["runs"]["tdc"][k])


def test_lqr_target_on_iso_road():
    """Ideal-force LQR with the default weights: >= 15 % less RMS sprung acceleration than passive
    with <= 15 % more RMS tyre deflection, ISO 8608 class C, 20 m/s, 10 s (the make-sim drive)."""
    params = load_params("seed")
    from plant_sim.physics.roads import from_spec
    road = from_spec(sim.DEFAULT_ROAD)
    cfg = design.controller_config(params)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pas = sim.run_metrics(params, sim.closed_loop(params, road, "passive"))
        lqr = sim.run_metrics(params, sim.closed_loop(params, road, "lqr_ideal", cfg))
    assert lqr["rms_sprung_accel"] <= 0.85 * pas["rms_sprung_accel"]
    assert lqr["rms_tire_deflection"] <= 1.15 * pas["rms_tire_deflection"]


def test_force_tracking_definition():
    act = load_params("seed").actuator
    r = np.array([100.0, 5000.0, -200.0])
    F = np.array([0.0, 100.0, 600.0, -150.0])
    m = metrics.force_tracking(act, r, F, np.zeros(4))
    lo, hi = metrics.reachable_force(act, F[:3], np.zeros(3))
    rc = np.clip(r, lo, hi)
    assert rc[1] < 5000.0                        # unreachable part is clipped
    assert m["rms_force_error"] == pytest.approx(metrics.rms(F[1:] - rc))
    assert m["rms_force_error_unclipped"] == pytest.approx(metrics.rms(F[1:] - r))
    assert m["rms_force_error_undelayed"] == pytest.approx(metrics.rms(F[:3] - r))


@pytest.mark.parametrize("name", ("seed", "low_leak", "authority"))
def test_failsafe_rides_like_the_passive_car(name):
    """The safe state from t = 0 (valve 0 V, bypass open) within +-10 % of the passive car,
    on the make-sim road shortened to 3 s; the bypass is open all the way through."""
    from plant_sim.physics.roads import from_spec
    params = load_params(name)
    road = from_spec("iso8608:C:20:3:1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pas = sim.run_metrics(params, sim.closed_loop(params, road, "passive"))
        res = sim.closed_loop(params, road, "failsafe", design.controller_config(params))
    fs = sim.run_metrics(params, res)
    assert np.all(res["u"] == 0.0) and np.all(res["bypass_opening"] == 1.0)
    for k in ("rms_sprung_accel", "rms_tire_deflection"):
        assert abs(fs[k] / pas[k] - 1.0) <= 0.10


def test_shipped_controller_goes_passive_where_the_valve_cannot_deliver():
    """low_leak on class D at 30 m/s: the piston flow exceeds the valve's capacity, the scheduler
    opens the bypass (most of the drive passive, the valve following the piston's flow there) and
    the ride stays near the passive car's, where TDC alone rides +139 %; on class A at 10 m/s it
    stays active and rides better. The first sched_settle periods ride passive at 0 V (the
    settle after the start), the follow after them."""
    from plant_sim.physics.roads import from_spec
    params = load_params("low_leak")
    cfg = design.controller_config(params)
    settle = cfg["sched_settle_periods"]
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for spec in ("iso8608:D:30:3:11", "iso8608:A:10:3:11"):
            road = from_spec(spec)
            pas = sim.run_metrics(params, sim.closed_loop(params, road, "passive"))
            res = sim.closed_loop(params, road, "tdc", cfg)
            m = sim.run_metrics(params, res)
            assert not res["strut_active"][:settle - 1].any() and not res["u"][:settle].any()
            passive = ~res["strut_active"]
            passive[:settle] = False
            xm = res["x_meas"][passive]
            follow = np.clip(cfg["open_loop_piston_V_per_mps"] * (xm[:, 1] - xm[:, 3]),
                             -params.actuator.v_max, params.actuator.v_max)
            assert np.allclose(res["u"][passive], follow, rtol=1e-12, atol=1e-12)
            out[spec] = (m["rms_sprung_accel"] / pas["rms_sprung_accel"] - 1.0,
                         float(np.mean(res["strut_active"])))
    acc_d, act_d = out["iso8608:D:30:3:11"]
    acc_a, act_a = out["iso8608:A:10:3:11"]
    assert act_d < 0.1 and acc_d < 0.02
    assert act_a > 0.9 and acc_a < -0.10


def test_road_step_goes_passive_before_the_strut_locks():
    """The evaluation's pothole (4 cm x 0.5 m) at 20 m/s on low_leak: the tyre deflection jumps
    more in one period than any ISO 8608 road moves it, the scheduler opens the bypass on the
    edge's first period (before the demand trips it) and the ride stays near the passive car's;
    without the road-step detector the strut locks before the bypass is open (+10 %). (After
    the start's settle: passive at 0 V for sched_settle periods.)"""
    from plant_sim.physics.roads import event_start, from_spec
    params = load_params("low_leak")
    cfg = design.controller_config(params)
    off = dict(cfg, sched_step_m=1.0)          # the detector off: beyond CHS_TireDefl's range
    road = from_spec("pothole:0.04:0.5:20:3:0.5")
    k_edge = int(round(event_start(road) / road.dt))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pas = sim.run_metrics(params, sim.closed_loop(params, road, "passive"))
        res = sim.closed_loop(params, road, "tdc", cfg)
        res_off = sim.closed_loop(params, road, "tdc", off)
    acc = sim.run_metrics(params, res)["rms_sprung_accel"] / pas["rms_sprung_accel"] - 1.0
    acc_off = sim.run_metrics(params, res_off)["rms_sprung_accel"] / pas["rms_sprung_accel"] - 1.0
    settle = cfg["sched_settle_periods"]
    first_passive = settle + int(np.argmax(~res["strut_active"][settle:]))
    first_passive_off = settle + int(np.argmax(~res_off["strut_active"][settle:]))
    assert k_edge <= first_passive <= k_edge + 2 < first_passive_off
    assert acc <= 0.005 and acc_off > 0.05
