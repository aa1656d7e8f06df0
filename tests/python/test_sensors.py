"""Sensors: bias, noise, quantisation to the DBC scales, saturation counted and warned."""
import dataclasses
import warnings

import cantools
import numpy as np
import pytest

from plant_sim.physics.params import load_params
from plant_sim.physics.plant import Plant
from plant_sim.physics.sensors import CHANNELS, DBC_PATH, SensorRangeWarning, Sensors

DB = cantools.database.load_file(str(DBC_PATH))
SCALES = [DB.get_message_by_name(m).get_signal_by_name(s).scale for _, m, s in CHANNELS]


class FakePlant:
    def __init__(self, x, force):
        self.state, self.force = tuple(x), force


def _quiet(params):
    zero = {f.name: 0.0 for f in dataclasses.fields(params.sensors)}
    return dataclasses.replace(params.sensors, **zero)


def test_noise_free_measurement_is_true_value_on_dbc_grid():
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
    assert sens.formats[0].scale == SCALES[0] == 1e-5  # read from the DBC, not duplicated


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
    susp = DB.get_message_by_name("PLANT_Chassis").get_signal_by_name("CHS_SuspDefl")
    assert m.x[0] == pytest.approx(32767 * susp.scale) and m.force == 32767.0   # the int16 rails
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # later clips are counted without a new warning
        for _ in range(9):
            sens.measure(fake)
    assert sens.saturation_counts == {"CHS_SuspDefl": 10, "CHS_BodyVel": 0, "CHS_TireDefl": 10,
                                      "ACT_WheelVel": 0, "ACT_Force": 10}


def test_plausibility_range_is_not_the_rail():
    """The DBC's minimum/maximum is the ECU's plausibility range: a reading beyond it is sent as
    read (the ECU rejects it), only the field clips."""
    p = load_params("seed")
    sens = Sensors(_quiet(p), seed=0)
    susp = DB.get_message_by_name("PLANT_Chassis").get_signal_by_name("CHS_SuspDefl")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = sens.measure(FakePlant([2 * susp.maximum, 0.0, 0.0, 0.0], 0.0))
    assert m.x[0] == pytest.approx(2 * susp.maximum) and sens.saturation_counts["CHS_SuspDefl"] == 0
