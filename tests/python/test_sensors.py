"""Sensors: the full-state comparison sensors (bias, noise, quantisation to the core's state counts,
saturation counted and warned) and the strut's sensors against their DBC signals."""
import dataclasses
import warnings

import cantools
import numpy as np
import pytest

from plant_sim.dbcfile import sensor_signals
from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant
from plant_sim.physics import sensors as sensors_mod
from plant_sim.physics.sensors import (CHANNELS, DBC_PATH, PartNoise, SensorRangeWarning, Sensors,
                                       StrutBusError, StrutSensors, state_counts, strut_bus,
                                       strut_channels)

DB = cantools.database.load_file(str(DBC_PATH))
COUNTS = state_counts()
SCALES = [COUNTS[k] for _, k in CHANNELS]


class FakePlant:
    def __init__(self, x, force):
        self.state, self.force = tuple(x), force


def _quiet(params):
    zero = {f.name: 0.0 for f in dataclasses.fields(params.sensors)}
    return dataclasses.replace(params.sensors, **zero)


def test_noise_free_measurement_is_true_value_on_the_count_grid():
    p = load_params("seed")
    sens = Sensors(_quiet(p), seed=0)
    plant = Plant(p)
    for k in range(50):
        plant.step(4.0, 0.2 * np.sin(0.1 * k))
    m = sens.measure(plant)
    true = list(plant.state) + [plant.force]
    got = list(m.x) + [m.force]
    for t, g, s in zip(true, got, SCALES):
        assert abs(g - t) <= 0.5 * s + 1e-15  # rounded to the nearest step
        assert abs(g / s - round(g / s)) < 1e-9  # on the grid
    assert sens.formats[0].scale == SCALES[0] == 1e-5  # read from state_counts.toml, not duplicated


def test_bias_and_noise_statistics():
    p = load_params("seed")
    cfg = dataclasses.replace(p.sensors, bias_body_vel=0.01, bias_force=-25.0,
                              noise_body_vel=2e-3, noise_force=10.0)
    sens = Sensors(cfg, seed=5)
    fake = FakePlant([0.0, 0.0, 0.0, 0.0], 100.0)
    ms = [sens.measure(fake) for _ in range(4000)]
    v = np.array([m.x[1] for m in ms])
    f = np.array([m.force for m in ms])
    assert v.mean() == pytest.approx(0.01, abs=3 * 2e-3 / np.sqrt(4000) + 1e-4)
    assert v.std() == pytest.approx(2e-3, rel=0.05)
    assert f.mean() == pytest.approx(75.0, abs=3 * 10.0 / np.sqrt(4000) + 0.5)
    assert f.std() == pytest.approx(10.0, rel=0.05)


def test_reproducible_from_seed():
    p = load_params("seed")
    fake = FakePlant([0.01, 0.1, 0.001, -0.2], 300.0)
    a = [Sensors(p.sensors, seed=2).measure(fake).x.tolist() for _ in range(2)]
    assert a[0] == a[1]


def test_saturation_counted_and_warned():
    p = load_params("seed")
    sens = Sensors(_quiet(p), seed=0)
    fake = FakePlant([0.5, 0.0, -0.05, 0.0], 40000.0)  # deflection, tyre, force out of range
    with pytest.warns(SensorRangeWarning) as rec:
        m = sens.measure(fake)
    assert len(rec) == 3
    assert m.x[0] == pytest.approx(32767 * COUNTS["x1"]) and m.force == 32767.0   # the int16 rails
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # later clips are counted without a new warning
        for _ in range(9):
            sens.measure(fake)
    assert sens.saturation_counts == {"susp_defl": 10, "body_vel": 0, "tire_defl": 10,
                                      "wheel_vel": 0, "force": 10}


class FakeStrut:
    def __init__(self, x1: float, a_s: float, a_u: float, p_load: float) -> None:
        self.state, self.force = (x1, 0.0, 0.0, 0.0), 0.0
        self.sprung_accel, self.unsprung_accel, self.p_load = a_s, a_u, p_load


def test_strut_parts_are_their_dbc_signals():
    """Each strut channel's DBC signal (SensorChannel) has the part's LSB as its scale, its rail
    fits the field, and the plausibility range (minimum/maximum) is the part's range: a rail
    reading is plausible, one LSB beyond it is not."""
    p = load_params("seed")
    chans = strut_channels(p, 1e-3)
    fmts = strut_bus(chans)
    frame = {ch: msg for msg, _, ch in sensor_signals()}     # the DBC's: which frame carries which part
    assert sorted(fmts) == sorted(c.name for c in chans)
    for c in chans:
        sig = DB.get_message_by_name(frame[c.name]).get_signal_by_name(fmts[c.name].name)
        rail = round(c.hi / c.lsb) * c.lsb
        assert sig.scale == pytest.approx(c.lsb, rel=1e-12)
        assert sig.minimum <= round(c.lo / c.lsb) * c.lsb and rail <= sig.maximum + 1e-9 * c.lsb
        assert rail + c.lsb > sig.maximum


def test_strut_bus_mismatch_raises(tmp_path):
    p = load_params("seed")
    text = DBC_PATH.read_text().replace("CHS_Travel : 48|16@1- (6.1E-005,0)", "CHS_Travel : 48|16@1- (1E-005,0)")
    bad = tmp_path / "bad.dbc"
    bad.write_text(text)
    with pytest.raises(StrutBusError, match="CHS_Travel"):
        StrutSensors(p, dbc_path=bad)


def test_strut_measure_values_is_measure():
    """The node's per-step path gives the readings measure() gives (the same noise streams)."""
    p = load_params("seed")
    a, b = StrutSensors(p, seed=3), StrutSensors(p, seed=3)
    for k in range(2500):         # across a noise block
        fake = FakeStrut(0.01 * np.sin(0.01 * k), 2.0 * np.cos(0.02 * k), 30.0 * np.sin(0.05 * k), 1e6)
        m = a.measure(fake)
        v = b.measure_values(fake)
        assert list(m.readings) == v
        assert m.force == b.force(v)


def test_each_part_has_its_own_noise_stream():
    """A part's samples depend on the run's seed and its own name only: adding parts before, between
    or after the others (or reordering them) leaves every other part's samples bit-identical, across
    noise blocks; another seed or another name is another stream."""
    names = ["body_accel", "wheel_accel", "height"]
    n = 2 * PartNoise.NOISE_BLOCK + 7

    def samples(seed, parts):
        noise = PartNoise(seed, parts)
        rows = [noise.next() for _ in range(n)]
        return {name: [r[i] for r in rows] for i, name in enumerate(parts)}

    base = samples(11, names)
    more = samples(11, ["a_new_part", "height", "body_accel", "another_part", "wheel_accel"])
    for name in names:
        assert more[name] == base[name]
    assert samples(12, names)["height"] != base["height"]
    assert more["a_new_part"] != base["body_accel"]


def test_adding_a_strut_part_leaves_the_others_readings(monkeypatch):
    """The strut's sensor set with and without one more part (a second height-type part on x1,
    appended as the last channel): every other part reads bit-identical values, noise included;
    the new part's own noise is drawn (its stream exists) but takes none of theirs."""
    p = load_params("seed")
    plain = StrutSensors(p, seed=7)
    n = len(plain.channels)
    base_channels = sensors_mod.strut_channels

    def with_extra(params, T):
        chans = base_channels(params, T)
        height = next(c for c in chans if c.name == "height")
        return chans + (dataclasses.replace(height, name="extra_height", lsb=8e-4),)

    monkeypatch.setattr(sensors_mod, "strut_channels", with_extra)
    monkeypatch.setattr(sensors_mod, "strut_bus", lambda chans, dbc_path=DBC_PATH: {})  # not on this DBC
    more = StrutSensors(p, seed=7)
    assert [c.name for c in more.channels] == [c.name for c in plain.channels] + ["extra_height"]
    for k in range(2500):         # across a noise block
        fake = FakeStrut(0.01 * np.sin(0.01 * k), 2.0 * np.cos(0.02 * k), 30.0 * np.sin(0.05 * k), 1e6)
        assert more.measure_values(fake)[:n] == plain.measure_values(fake)
