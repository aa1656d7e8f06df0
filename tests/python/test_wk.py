"""ISO 2631-1 Wk weighting (plant_sim.sim.wk) against the standard's Table 3."""
import numpy as np
import pytest
from scipy import signal

from plant_sim.sim import wk


@pytest.mark.parametrize("f, factor", sorted(wk.TABLE3_WK.items()))
def test_analog_gain_matches_table3(f, factor):
    # Table 3 prints 3 significant figures: 0.5 % covers its rounding
    assert abs(wk.response(f)) * 1000.0 == pytest.approx(factor, rel=5e-3)


def test_polynomial_form_equals_factored_form():
    num, den = wk.analog_tf()
    f = np.array([0.3, 1.0, 4.0, 6.3, 16.0, 80.0])
    _, h = signal.freqs(num, den, worN=2 * np.pi * f)
    assert np.allclose(h, wk.response(f), rtol=1e-9)


@pytest.mark.parametrize("f", [2.0, 5.0, 8.0, 20.0])
def test_weighted_rms_of_a_sine(f):
    fs = 1000.0
    t = np.arange(int(30 * fs)) / fs
    a = 1.5 * np.sin(2 * np.pi * f * t)
    assert wk.weighted_rms(a, fs) == pytest.approx(1.5 / np.sqrt(2) * abs(wk.response(f)), rel=5e-3)


def test_dc_is_removed():
    # a constant is a step at t = 0 for the filter: the 0.4 Hz band limit lets it decay
    aw = wk.weighted(np.full(20000, 3.0), 1000.0)
    assert np.max(np.abs(aw[-2000:])) < 0.01 * 3.0
