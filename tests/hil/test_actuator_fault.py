"""An actuator the design did not cover, over vcan: the plant node cuts its actuator's leakage to
a tenth at 1 s (scenarios.ACTUATOR_FAULT; the seed actuator's one-period gain goes up ~8x, beyond
the TDC's bound). The ECU's oscillation monitor must see the oscillation from the valve voltage
alone, report DETUNED in ECU_Status within BOUND_DETUNE_MS, stay ACTIVE (no fail-safe: halving
the feedback is enough here), and the valve must be quiet again; the trace shows it."""
import numpy as np

import scenarios
from conftest import needs_vcan, PARAMS, ROOT

pytestmark = needs_vcan


def _nyquist_share(u):
    """Share of periods in which the valve-voltage increment changes sign by more than the
    monitor's |du| threshold (its own fast-oscillation pattern; the design's osc_du_thr_V)."""
    from plant_sim.control.design import controller_config
    thr = controller_config(PARAMS)["osc_du_thr_V"]
    du = np.diff(u)
    return float(np.mean((du[1:] * du[:-1] < 0) & (np.abs(du[1:]) > thr) & (np.abs(du[:-1]) > thr)))


def test_detected_reported_and_the_ecu_stays_active(actuator_drive):
    from plant_sim.hil.rig import BOUND_DETUNE_MS, FLAG
    (r,) = actuator_drive["hil"]["faults"]
    assert r["kind"] == "actuator" and r["ok"], r
    assert r["detect_ms"] <= BOUND_DETUNE_MS
    assert r["left_active_ms"] is None
    assert r["flags_seen"] & FLAG["DETUNED"] and not r["flags_seen"] & FLAG["OSC_PERSISTS"]


def test_the_valve_oscillated_and_is_quiet_again(actuator_drive):
    rec = np.load(ROOT / "build" / "hil" / "test-actuator" / "plant.npz")
    u = rec["u"]
    ks = int(scenarios.ACTUATOR_FAULT["start"] * 1000)
    before, onset, after = u[ks - 500:ks], u[ks:ks + 30], u[ks + 500:]
    # measured 2026-12-18 at the monitor's threshold (0.646 V on seed): 0.008 before (the most of
    # any 0.5 s before the fault), 1.0 at the onset, 0.0 once de-tuned; DETUNED 20 ms after it
    assert _nyquist_share(onset) > 0.3            # the strong actuator made the loop ring
    assert _nyquist_share(before) < 0.05
    assert _nyquist_share(after) < 0.1


def test_trace_shows_detuned_from_then_on(actuator_drive):
    from plant_sim.bus import trace
    from plant_sim.bus.codec import Codec
    from plant_sim.bus.flags import word as fault_word
    from plant_sim.hil.rig import FLAG
    tr = trace.read(ROOT / "build" / "hil" / "test-actuator" / "trace.log")
    tags = trace.sim_step_tags(tr)
    (r,) = actuator_drive["hil"]["faults"]
    k_det = r["start_ms"] + r["detect_ms"]
    codec = Codec()     # the fault word from the DBC's ST_Flt* signals, not from byte offsets
    flags = [(k, fault_word(codec.decode_frame(fr.id, fr.data))) for fr, k in zip(tr.frames, tags)
             if fr.id == trace.ID_STATUS and codec.frame_ok(fr.id, fr.data)]
    assert flags
    assert all(not f & FLAG["DETUNED"] for k, f in flags if k < r["start_ms"])
    assert all(f & FLAG["DETUNED"] for k, f in flags if k >= k_det)
