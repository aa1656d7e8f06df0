"""The sensor-health monitor's Python side (docs/sensor-monitor.md): thresholds derived from
[strut_sensors] (the stuck bound against a Monte Carlo of the healthy part), the header, the
golden model against the committed vectors, and the strut-sensor fault modes of StrutSensors."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

from plant_sim.control import sens_monitor as sm
from plant_sim.control import sens_vectors as sv
from plant_sim.control.sens_golden import (SENS_FAULT, SENS_OK, WHY_DRIFT, WHY_SATURATED, WHY_STUCK,
                                           SensorMonitor)
from plant_sim.physics.params import load_params
from plant_sim.physics.sensors import STRUT_SIGNALS, StrutFault, StrutFaultError, StrutSensors, strut_channels

VECTORS = sorted(sv.DEFAULT_OUT.glob("*.csv"))


@pytest.fixture(scope="module")
def seed():
    return load_params("seed")


def test_vectors_exist():
    assert len(VECTORS) == len(sv.SETS) * len(sv.SCENARIOS)


@pytest.mark.parametrize("path", VECTORS, ids=lambda p: p.name)
def test_golden_replays_vector_bit_for_bit(path):
    assert sv.replay(path) is None


@pytest.mark.parametrize("name", sm.CHANNELS)
def test_stuck_bound_holds_for_the_healthy_part(seed, name):
    """The repeat bound q is an upper bound of the healthy part's run tail at rest: a run of r
    repeats is at most as frequent as q^r (1e6 samples of the part's own noise, low-pass and LSB,
    at its rated bias plus a third of an LSB)."""
    c = {ch.name: ch for ch in strut_channels(seed, 1e-3)}[name]
    q = sm.repeat_probability(c)
    rng = np.random.default_rng(3)
    n = 1_000_000
    s = lfilter([1.0 - c.pole], [1.0, -c.pole], c.sd * rng.standard_normal(n)) + c.bias + c.lsb / 3.0
    r = np.round(s / c.lsb).astype(np.int64)
    same = np.concatenate(([0], (r[1:] == r[:-1]).astype(np.int8), [0]))
    edges = np.flatnonzero(np.diff(same))
    runs = edges[1::2] - edges[::2]
    for k in range(1, 8):
        measured = (runs >= k).sum() / n
        assert measured <= q ** k, (k, measured, q ** k)
    th = sm.thresholds(seed)
    reps = th["channels"][name]["stuck_repeats"]
    assert q ** reps <= th["false_alarm_per_period"] < q ** (reps - 1)


def test_thresholds_from_params(seed):
    th = sm.thresholds(seed)
    s = seed.strut_sensors
    fx = sm.to_fixed(seed)
    tu = sm.load_tuning()
    p_rail = round(s.pressure_range / s.pressure_lsb)
    assert fx["rail"] == [round(s.body_accel_range / s.body_accel_lsb), round(s.wheel_accel_range / s.wheel_accel_lsb),
                          round(s.height_range / s.height_lsb), p_rail, p_rail]
    assert fx["rail_lo"] == [-r for r in fx["rail"][:3]] + [0, 0]     # the pressures read 0..range
    lim = s.body_accel_bias * (1 + tu.drift_margin)
    assert fx["bias_limit_q16"][0] == round(lim / s.body_accel_lsb * 65536)
    assert fx["sat_repeats"] == [math.ceil(tu.sat_hold_ms) - 1] * 3 + [math.ceil(tu.sat_hold_pressure_ms) - 1] * 2
    # the pressure sum: off its learned reference by both rated transducer offsets of one sign
    # x (1 + margin); the reference within the supply's regulation band plus those offsets
    plim = 2 * s.pressure_bias * (1 + tu.drift_margin)
    n_ref = 1 << fx["psum_learn_log2"]
    assert n_ref == math.ceil(tu.pressure_reference_ms)
    assert fx["psum_dev_q"] == math.floor(plim / s.pressure_lsb * n_ref)
    band = seed.actuator.Ps * seed.actuator.supply_band + 2 * s.pressure_bias
    assert fx["psum_lo"] == math.ceil((seed.actuator.Ps - band) / s.pressure_lsb)
    assert fx["psum_hi"] == math.floor((seed.actuator.Ps + band) / s.pressure_lsb)
    # a healthy chamber stays off both pressure rails: |Pl| <= p_relief < Ps
    lo, hi = (seed.actuator.Ps - seed.actuator.p_relief) / 2, (seed.actuator.Ps + seed.actuator.p_relief) / 2
    assert 0 < lo / s.pressure_lsb and hi / s.pressure_lsb < p_rail
    assert fx["drift_periods"] == math.ceil(tu.drift_hold_ms)
    assert th["channels"]["body_accel"]["bias_limit"] == pytest.approx(lim)


def test_header_text(seed, tmp_path):
    p = tmp_path / "sens_config.h"
    sm.write_header(seed, p)
    txt = p.read_text()
    fx = sm.to_fixed(seed)
    assert "GENERATED" in txt and "#define SENS_CONFIG_INIT" in txt
    assert ".rail = { " + ", ".join(str(v) for v in fx["rail"]) + " }" in txt
    assert f".drift_periods = {fx['drift_periods']}," in txt


def test_bad_tuning_raises(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text("[stuck]\nfalse_alarm_per_period = 2.0\n[saturated]\nhold_ms = 20.0\npressure_hold_ms = 5.0\n"
                 "[drift]\nmargin = 0.5\nhold_ms = 50.0\npressure_reference_ms = 256.0\n")
    with pytest.raises(sm.SensMonitorError, match="false_alarm_per_period"):
        sm.load_tuning(p)
    p.write_text("[stuck]\nfalse_alarm_per_period = 1e-9\n")
    with pytest.raises(sm.SensMonitorError, match="missing key 'saturated'"):
        sm.load_tuning(p)


def test_pressure_reference_window_is_a_power_of_two(seed):
    tu = sm.load_tuning()
    for ms in (200.0, 8192.0):              # not a power of two; beyond the core's 2^12
        with pytest.raises(sm.SensMonitorError, match="pressure_reference_ms"):
            sm.thresholds(seed, replace(tu, pressure_reference_ms=ms))
    assert sm.to_fixed(seed, replace(tu, pressure_reference_ms=4096.0))["psum_learn_log2"] == 12


def test_cli_one_line_error(capsys, tmp_path):
    assert sm.main(["--params", "nope", "--header", str(tmp_path / "h.h")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0]


def test_golden_monitor_verdicts(seed):
    fx = sm.to_fixed(seed)
    mon = SensorMonitor(fx)
    ps = (fx["psum_lo"] + fx["psum_hi"]) // 2

    def press(k):                           # a healthy pair: moving, its sum the supply's
        return (ps // 2 + k % 2, ps - ps // 2 - k % 2)
    n = fx["stuck_repeats"][0]
    for k in range(n):                      # n readings: n - 1 repeats of the body's 5
        assert mon.step((5, k % 2, -(k % 2), *press(k)), (0, 0)) == (SENS_OK, 0)
    assert mon.step((5, 0, 1, *press(n)), (0, 0)) == (SENS_FAULT, 1) and mon.why == [WHY_STUCK, 0, 0, 0, 0]
    mon.reset()
    for k in range(fx["sat_repeats"][1] + 1):   # the other channels move: no stuck verdict
        st, mask = mon.step((k % 2, -fx["rail"][1], -(k % 2), *press(k)), (0, fx["bias_limit_q16"][1] + 1))
    assert mask == 2 and mon.why[1] & WHY_SATURATED
    mon.reset()
    for k in range(fx["drift_periods"]):
        st, mask = mon.step((k % 2, k % 3, k % 2, *press(k)), (-fx["bias_limit_q16"][0] - 1, fx["bias_limit_q16"][1]))
    assert (st, mask) == (SENS_FAULT, 1) and mon.why[0] == WHY_DRIFT
    mon.reset()
    for k in range(fx["sat_repeats"][3] + 1):   # a transducer dropped out to 0: its low rail
        st, mask = mon.step((k % 2, -(k % 2), k % 2, 0, press(k)[1]), (0, 0))
    assert (st, mask) == (SENS_FAULT, 8) and mon.why == [0, 0, 0, WHY_SATURATED, 0]
    mon.reset()
    n_ref = 1 << fx["psum_learn_log2"]
    for k in range(n_ref):                  # the sum's reference: learned, nothing judged
        assert mon.step((k % 2, -(k % 2), k % 2, *press(k)), (0, 0)) == (SENS_OK, 0)
    assert mon.psum_acc == n_ref * ps
    off = fx["psum_dev_q"] // n_ref + 1     # the sum a count beyond its limit: both pressures
    for k in range(fx["drift_periods"]):
        st, mask = mon.step((k % 2, -(k % 2), k % 2, press(k)[0] + off, press(k)[1]), (0, 0))
    assert (st, mask) == (SENS_FAULT, 24) and mon.why[3:] == [WHY_DRIFT, WHY_DRIFT]
    mon.reset()
    for k in range(5000):                   # pressures not from a fresh frame: not read (sens_press_t.fresh)
        assert mon.step((k % 2, -(k % 2), k % 2, 0, 0), (0, 0), p_fresh=False) == (SENS_OK, 0)
    assert mon.repeats[3:] == [0, 0] and mon.beyond[2] == 0


class _Still:
    """A plant at rest (StrutMeasured)."""
    state = (0.0, 0.0, 0.0, 0.0)
    force = 0.0
    sprung_accel = 0.0
    unsprung_accel = 0.0
    p_load = 0.0


def _readings(p, faults, n=200, seed=9):
    sens = StrutSensors(p, seed=seed, T=1e-3, faults=faults)
    return np.array([[m.body_accel, m.wheel_accel, m.travel, m.pressure_a, m.pressure_b]
                     for m in (sens.measure(_Still()) for _ in range(n))])


def test_strut_fault_modes(seed):
    healthy = _readings(seed, ())
    ch = {c.name: c for c in strut_channels(seed, 1e-3)}
    stuck = _readings(seed, (StrutFault("body_accel", "stuck", 0.1),))
    assert np.all(stuck[100:, 0] == healthy[99, 0]) and np.array_equal(stuck[:100], healthy[:100])
    assert np.array_equal(stuck[:, 1:], healthy[:, 1:])      # the same noise on the other channels
    drop = _readings(seed, (StrutFault("wheel_accel", "dropout", 0.05, end=0.15),))
    assert np.all(drop[50:150, 1] == 0.0) and np.array_equal(drop[150:, 1], healthy[150:, 1])
    rail = _readings(seed, (StrutFault("height", "saturated", 0.0, value=-1.0),))
    assert np.all(rail[:, 2] == ch["height"].read(-seed.strut_sensors.height_range)[0])
    drift = _readings(seed, (StrutFault("body_accel", "drift", 0.1, rate=10.0),))
    assert np.array_equal(drift[:101, 0], healthy[:101, 0])
    # the offset ramps through the part's low-pass: 10 m/s^2 per s x 0.1 s = 1 m/s^2 at the end
    assert np.mean(drift[-5:, 0] - healthy[-5:, 0]) == pytest.approx(10.0 * 0.099, abs=0.05)


@pytest.mark.parametrize("kw, match", [
    (dict(channel="tyre", mode="stuck", onset=0.0), "channel 'tyre'"),
    (dict(channel="body_accel", mode="frozen", onset=0.0), "mode 'frozen'"),
    (dict(channel="body_accel", mode="stuck", onset=1.0, end=0.5), "onset < end"),
    (dict(channel="body_accel", mode="drift", onset=0.0), "rate"),
])
def test_strut_fault_rejects(kw, match):
    with pytest.raises(StrutFaultError, match=match):
        StrutFault(**kw)
    assert "body_accel" in STRUT_SIGNALS


def test_campaign_kinds_and_bounds(seed):
    from types import SimpleNamespace

    from plant_sim.hil import rig
    from plant_sim.hil import strut_faults as sf
    win = [SimpleNamespace(kind="strut_drift", start=2.0, end=5.0, params={"channel": "wheel_accel"}),
           SimpleNamespace(kind="burst", start=1.0, end=2.0, params={}),
           SimpleNamespace(kind="strut_dropout", start=1.0, end=3.0, params={"channel": "height", "value": -0.1})]
    got = sf.to_strut_faults(win, seed)
    assert got == [StrutFault("wheel_accel", "drift", 2.0, 5.0, rate=seed.strut_sensors.wheel_accel_bias),
                   StrutFault("height", "dropout", 1.0, 3.0, value=-0.1)]
    with pytest.raises(StrutFaultError, match="no key 'chanel'"):
        sf.strut_fault("strut_stuck", 0.0, 1.0, {"chanel": "height"})
    with pytest.raises(StrutFaultError, match="needs a channel"):
        sf.strut_fault("strut_stuck", 0.0, 1.0, {})
    with pytest.raises(StrutFaultError, match="no bias state"):
        sf.detect_latency_ms("strut_drift", "height", seed)
    fx = sm.to_fixed(seed)
    assert sf.detect_latency_ms("strut_stuck", "body_accel", seed) == fx["stuck_repeats"][0]
    assert sf.detect_latency_ms("strut_saturated", "pressure_a", seed) == fx["sat_repeats"][3] + 1
    # the pressure sum's drift: limit + 4 sd of its noise at the rate, plus the hold
    fast_p, slow_p = (sf.detect_latency_ms("strut_drift", "pressure_b", seed, r) for r in (1e5, 1e4))
    assert fx["drift_periods"] < fast_p < slow_p
    assert all(sf.CHANNEL_FLAG[c] == "ACT_SENSOR" for c in sm.PRESSURES)
    assert sf.detect_latency_ms("strut_saturated", "wheel_accel", seed) == fx["sat_repeats"][1] + 1
    # a faster drift is caught sooner; the bound carries the hold
    fast, slow = (sf.detect_latency_ms("strut_drift", "body_accel", seed, r) for r in (4.9, 0.049))
    assert fx["drift_periods"] < fast < slow
    for k in sf.STRUT_FAULT_KINDS:
        e = rig.EXPECT[k]
        extra = sf.campaign_latency_ms(k) - rig.RX_TIMEOUT_MS
        assert e["zero_v"] and e["latched"]
        assert e["detect_ms"] == pytest.approx(rig.BOUND_DETECT_MS + extra)
        assert e["zero_v_ms"] == pytest.approx(rig.BOUND_ZERO_V_MS + extra)
        assert e["passive_ms"] == pytest.approx(rig.BOUND_PASSIVE_MS + extra)


def test_node_parses_the_strut_faults(seed):
    """The plant node takes the strut_* kinds in its --faults syntax (JSON and dicts), hands them
    to its StrutSensors as StrutFaults, and rejects a bad channel or key in one line."""
    from plant_sim.hil import node
    from plant_sim.hil import strut_faults as sf
    spec = ('[{"kind": "strut_stuck", "start": 1, "end": 2, "channel": "body_accel"},'
            ' {"kind": "strut_saturated", "start": 3, "end": 4, "channel": "pressure_a", "value": -1}]')
    faults = node.parse_faults(spec)
    assert [f.kind for f in faults] == ["strut_stuck", "strut_saturated"]
    assert all(k in node.PLANT_FAULTS for k in sf.STRUT_FAULT_KINDS)
    assert sf.to_strut_faults(faults, seed) == [StrutFault("body_accel", "stuck", 1.0, 2.0),
                                                StrutFault("pressure_a", "saturated", 3.0, 4.0, value=-1.0)]
    with pytest.raises(node.FaultError, match="strut fault channel 'wheel'; valid: body_accel") as e:
        node.parse_faults([{"kind": "strut_drift", "start": 1, "end": 5, "channel": "wheel"}])
    assert "\n" not in str(e.value)
    with pytest.raises(node.FaultError, match="no key 'rat'"):
        node.parse_faults([{"kind": "strut_drift", "start": 1, "end": 5, "channel": "body_accel", "rat": 1}])


def test_expected_reason_is_the_dbc_name(seed):
    from plant_sim.dbcfile import value_table
    from plant_sim.hil import strut_faults as sf
    names = set(value_table("ECU_Status", "ST_SensMon").values())
    got = {k: sf.expected_reason(k, {"channel": "body_accel"}, seed) for k in sf.STRUT_FAULT_KINDS}
    assert got == {"strut_stuck": "STUCK", "strut_drift": "DRIFT", "strut_dropout": "STUCK",
                   "strut_saturated": "SATURATED"} and set(got.values()) <= names
    # a dropout that reads the rail (an open analog input at 0 V) is a saturated verdict
    assert sf.expected_reason("strut_dropout", {"channel": "height", "value": -0.1}, seed) == "SATURATED"
    # a pressure transducer's 0 is its low rail
    assert sf.expected_reason("strut_dropout", {"channel": "pressure_b"}, seed) == "SATURATED"
    assert sf.expected_reason("strut_dropout", {"channel": "height", "value": -0.05}, seed) == "STUCK"
