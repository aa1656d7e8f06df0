"""The safe state on low_leak and authority over vcan (issue 11): a sustained fault during a drive
(scenarios.SAFE_STATE_FAULTS: a chassis sensor fault, then the ECU process killed) must
  - reach the safe state within the fault campaign's bounds: detected in ECU_Status <= 15.5 ms,
    strut passive (CMD_StrutActive = 0) <= 5.5 ms, valve at 0 V <= 55.5 ms, never re-closed on the
    way, ACTIVE again after the fault (plant_sim.hil.rig.fault_report);
  - show it in the trace: every ECU_ValveCmd before the fault has CMD_StrutActive = 1, from the
    first 0 to the end of the fault every one has 0, and 1 again once the ECU is ACTIVE; with the
    ECU dead there is no command at all and the plant keeps its bypass open itself;
  - ride like the passive car: RMS sprung acceleration and tyre deflection over the safe-state
    window within 10 % of the passive car's on the same road window (offline, same plant, from
    the same state: plant_sim.hil.rig.safe_state_ride), with the plant's bypass valve open.
"""
import numpy as np
import pytest

import scenarios
from plant_sim.control import design
from conftest import ROOT, _drive, needs_vcan
from plant_sim.hil.rig import SAFE_RIDE_TOL

pytestmark = needs_vcan

_DRIVES: dict = {}


def _safe_drive(params: str) -> dict:
    if params not in _DRIVES:
        _DRIVES[params] = _drive(f"test-safe-{params}", params=params,
                                 duration=scenarios.SAFE_STATE_DRIVE_S, faults=scenarios.SAFE_STATE_FAULTS)
    return _DRIVES[params]


CASES = [(s, i) for s in scenarios.SAFE_STATE_SETS for i in range(len(scenarios.SAFE_STATE_FAULTS))]
IDS = [f"{s}-{scenarios.SAFE_STATE_FAULTS[i]['kind']}" for s, i in CASES]


@pytest.mark.parametrize("params,i", CASES, ids=IDS)
def test_safe_state_within_bounds(params, i):
    r = _safe_drive(params)["hil"]["faults"][i]
    assert r["kind"] == scenarios.SAFE_STATE_FAULTS[i]["kind"]
    print(f"{params} {r['kind']}: detect {r.get('detect_ms')} ms, strut passive {r['passive_ms']} ms, "
          f"0 V {r['zero_v_ms']} ms, recovered {r['recover_ms']} ms")
    assert r["ok"], r
    assert r["passive_ms"] <= r["bounds_ms"]["passive"] and r["zero_v_ms"] <= r["bounds_ms"]["zero_v"]


REACTIVATION_PERIODS = 20


@pytest.mark.parametrize("params,i", CASES, ids=IDS)
def test_trace_shows_strut_passive(params, i):
    from plant_sim.bus import trace
    from plant_sim.bus.codec import Codec
    codec = Codec()
    drv = _safe_drive(params)
    rep = drv["hil"]["faults"][i]
    tr = trace.read(ROOT / "build" / "hil" / f"test-safe-{params}" / "trace.log")
    tags = trace.sim_step_tags(tr)
    ks, ke = rep["start_ms"], rep["end_ms"]
    cmds = [(k, codec.decode_frame(f.id, f.data)["CMD_StrutActive"]) for f, k in zip(tr.frames, tags)
            if f.id == trace.ID_CMD and codec.frame_ok(f.id, f.data)]
    before = [s for k, s in cmds if ks - 100 <= k < ks]
    assert before and all(s == 1 for s in before)                  # active strut before the fault
    if rep["kind"] == "kill_ecu":
        assert not [k for k, _ in cmds if ks + 5 <= k < ke]         # a dead ECU sends nothing ...
        strut = np.load(ROOT / "build" / "hil" / f"test-safe-{params}" / "plant.npz")["strut"]
        assert not strut[ks + 1:ke].any()                          # ... and the plant goes passive
    else:
        k_off = ks + rep["passive_ms"]
        during = [s for k, s in cmds if k_off <= k < ke]
        assert during and all(s == 0 for s in during)
    # closed again once ACTIVE: the re-activation closes the bypass (the safe state's exit) once
    # the estimate has settled (the law's sched_settle periods on the passive path at 0 V after a
    # restart, ctl.c). Later the ride scheduler may open it on its own: a ride decision, not the
    # safe state, so the window is the activation's 20 periods from the close
    settle = int(design.controller_config(params)["sched_settle_periods"])
    k_back = ke + rep["recover_ms"]
    closed = [k for k, s in cmds if k_back <= k <= k_back + settle + 1 and s == 1]
    assert closed, (k_back, settle)
    after = [s for k, s in cmds if closed[0] <= k < closed[0] + REACTIVATION_PERIODS]
    assert after and all(s == 1 for s in after)


@pytest.mark.parametrize("params,i", CASES, ids=IDS)
def test_safe_state_rides_like_the_passive_car(params, i):
    sr = _safe_drive(params)["hil"]["faults"][i]["safe_state_ride"]
    assert sr is not None
    rel = sr["relative_to_passive"]
    print(f"{params} {scenarios.SAFE_STATE_FAULTS[i]['kind']}: safe state {sr['window_ms']} ms: "
          f"accel {100 * rel['rms_sprung_accel']:+.2f} %, tyre {100 * rel['rms_tire_deflection']:+.2f} %, "
          f"travel {100 * rel['rms_susp_travel']:+.2f} % vs passive; bypass opening >= "
          f"{sr['bypass_opening_min']:.3f}, |u| <= {sr['valve_max_abs_V']:.3f} V")
    assert sr["valve_max_abs_V"] == 0.0
    assert abs(rel["rms_sprung_accel"]) <= SAFE_RIDE_TOL
    assert abs(rel["rms_tire_deflection"]) <= SAFE_RIDE_TOL
    assert sr["ok"]


@pytest.mark.parametrize("params,i", CASES, ids=IDS)
def test_reactivation_is_bumpless(params, i):
    """After the fault the strut comes back within the law's own force limit (the most the LQR
    ever asks for) and the valve below its limit, to the end of the drive (offline the same:
    tests/python/test_reactivation.py). CI 2026-12-17, low_leak after the ECU restart: 15 kN and
    +-10 V, the node taking each answer to the tick before (plant_sim.hil.node, rx_cmd_late)."""
    from plant_sim.control import design
    from plant_sim.physics.params import load_params
    cfg = design.controller_config(load_params(params))
    reps = _safe_drive(params)["hil"]["faults"]
    rep = reps[i]
    rec = np.load(ROOT / "build" / "hil" / f"test-safe-{params}" / "plant.npz")
    k_back = rep["end_ms"] + rep["recover_ms"]
    k_end = reps[i + 1]["start_ms"] if i + 1 < len(reps) else len(rec["u"])   # the next fault or the end
    F, u = np.abs(rec["F"][k_back:k_end]), np.abs(rec["u"][k_back:k_end])
    print(f"{params} {rep['kind']}: after ACTIVE ({k_back}-{k_end} ms) max |F| {F.max():.0f} N "
          f"(limit {cfg['force_limit_N']:.0f}), max |u| {u.max():.2f} V (limit {cfg['v_max_V']:g})")
    assert F.max() <= cfg["force_limit_N"]
    assert u.max() < cfg["v_max_V"]


def test_safe_drives_trace_consistent():
    for params in scenarios.SAFE_STATE_SETS:
        cons = _safe_drive(params)["hil"]["consistency"]
        assert cons["all_ok"], {k: v for k, v in cons.items() if isinstance(v, dict) and not v["ok"]}
