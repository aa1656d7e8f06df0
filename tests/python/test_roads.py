"""Road inputs: ISO 8608 PSD and class, reproducibility, shapes, and the zr/zr_dot consistency."""
import math

import numpy as np
import pytest
from scipy.signal import welch

from plant_sim.physics import roads

DT = 1e-3


@pytest.mark.parametrize("cls", ["A", "B", "C", "D", "E"])
def test_iso8608_psd_matches_class(cls):
    """Welch estimate of the displacement PSD over spatial frequency (independent of the
    synthesis grid) against Gd(n) = Gd(n0) (n/n0)^-2 in octave bands inside the ISO band, and the
    fitted Gd(n0) classifies the road into its class."""
    speed, duration = 20.0, 100.0  # 2 km of road
    road = roads.iso8608(cls, speed, duration, DT, seed=11)
    ds = speed * DT  # m between samples
    seg = int(round(100.0 / ds))  # 100 m segments: 0.01 cycles/m resolution, ~39 segments
    n, g = welch(road.zr, fs=1.0 / ds, nperseg=seg, window="hann", detrend="constant")
    edges = 0.04 * 2.0 ** np.arange(7)  # octave bands 0.04 .. 2.56 cycles/m
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (n >= lo) & (n < hi)
        ratio = g[band].mean() / roads.iso8608_psd(cls, n[band]).mean()
        assert ratio == pytest.approx(1.0, abs=0.15), (cls, lo, hi, ratio)
    # Least-squares fit of log Gd with the standard's slope w = 2 over the band.
    band = (n >= 0.04) & (n <= 2.5)
    gd_n0 = np.exp(np.mean(np.log(g[band] * (n[band] / roads.ISO8608_N0) ** roads.ISO8608_W)))
    mean = roads.ISO8608_GD_N0[cls]
    w = roads.ISO8608_CLASS_HALF_WIDTH
    assert mean / w < gd_n0 < mean * w, (cls, gd_n0)


def test_iso8608_periodogram_exact_at_harmonics():
    """The synthesis puts exactly Gd(n_k) dn of variance (times two for one-sided) at each
    harmonic n_k = k / (drive length) in the ISO band, and nothing outside it."""
    speed, duration = 20.0, 10.0
    road = roads.iso8608("C", speed, duration, DT, seed=1)
    N = len(road)
    length = speed * N * DT
    X = np.fft.rfft(road.zr)
    n = np.arange(len(X)) / length
    psd = 2.0 * np.abs(X) ** 2 / N ** 2 * length  # one-sided, m^3
    band = (n >= roads.ISO8608_N_MIN) & (n <= roads.ISO8608_N_MAX)
    np.testing.assert_allclose(psd[band], roads.iso8608_psd("C", n[band]), rtol=1e-9)
    assert np.all(psd[~band][1:] < 1e-20)


def test_iso8608_reproducible_and_seeded():
    a = roads.iso8608("C", 20.0, 5.0, DT, seed=3)
    b = roads.iso8608("C", 20.0, 5.0, DT, seed=3)
    c = roads.iso8608("C", 20.0, 5.0, DT, seed=4)
    assert np.array_equal(a.zr, b.zr) and np.array_equal(a.zr_dot, b.zr_dot)
    assert not np.allclose(a.zr, c.zr)
    assert roads.from_spec("iso8608:C:20:5:3").zr.tolist() == a.zr.tolist()


def test_classes_scale_by_four():
    rms = [roads.iso8608(c, 20.0, 10.0, DT, seed=5).zr.std() for c in "ABCDE"]
    np.testing.assert_allclose(np.diff(np.log2(rms)), 1.0, atol=1e-12)  # 4x PSD = 2x RMS


@pytest.mark.parametrize("spec", ["iso8608:D:15:3:2", "bump:0.05:2:10:3", "pothole:0.04:0.5:10:3",
                                  "sweep:0.005:0.5:25:4", "white:1e-4:3:0", "zero:2"])
def test_zr_dot_is_mean_velocity_over_each_step(spec):
    """Holding zr_dot[k] over step k reproduces zr at every sample (what Plant.step assumes)."""
    road = roads.from_spec(spec)
    rebuilt = road.zr[0] + np.concatenate(([0.0], np.cumsum(road.zr_dot[:-1]) * DT))
    np.testing.assert_allclose(rebuilt, road.zr, atol=1e-12)
    assert np.allclose(np.diff(road.t), DT) and len(road.t) == len(road.zr) == len(road.zr_dot)


def test_bump_and_pothole_shapes():
    b = roads.bump(0.05, 2.0, 10.0, 2.0, DT, start=0.5)
    assert b.zr.max() == pytest.approx(0.05, rel=1e-4) and b.zr.min() == 0.0
    inside = b.t[b.zr > 0]
    assert inside[0] == pytest.approx(0.5, abs=2 * DT) and inside[-1] == pytest.approx(0.7, abs=2 * DT)
    p = roads.pothole(0.04, 0.5, 10.0, 2.0, DT, start=0.5, edge=0.05)
    assert p.zr.min() == pytest.approx(-0.04) and p.zr.max() == 0.0
    bottom = p.t[np.isclose(p.zr, -0.04)]
    assert bottom[0] == pytest.approx(0.505, abs=2 * DT) and bottom[-1] == pytest.approx(0.545, abs=2 * DT)
    assert p.zr[-1] == 0.0


def test_sine_sweep_frequency_and_amplitude():
    r = roads.sine_sweep(0.01, 1.0, 20.0, 10.0, DT)
    assert np.abs(r.zr).max() == pytest.approx(0.01, rel=1e-4)
    # Exponential sweep: instantaneous frequency f(t) = f0 (f1/f0)^(t/T); half a period between
    # zero crossings.
    sign = np.signbit(r.zr)
    crossings = r.t[1:][sign[1:] != sign[:-1]]
    mid = 0.5 * (crossings[1:] + crossings[:-1])
    f_inst = 1.0 * (20.0 / 1.0) ** (mid / 10.0)
    np.testing.assert_allclose(np.diff(crossings), 0.5 / f_inst, rtol=0.05)


def test_white_velocity_intensity():
    W = 2e-4
    r = roads.white_velocity(W, 200.0, DT, seed=9)
    assert np.var(r.zr_dot) * DT == pytest.approx(W, rel=0.01)


@pytest.mark.parametrize("bad", ["iso8608:Z:20:10", "iso8608:C:20", "bump:a:2:10:3", "nope:1",
                                 "zero:1:2"])
def test_from_spec_rejects(bad):
    with pytest.raises(ValueError):
        roads.from_spec(bad)


def test_event_start_marks_the_level_lead_in_only():
    event_start, from_spec = roads.event_start, roads.from_spec
    assert event_start(from_spec("bump:0.05:2:10:3:0.5")) == pytest.approx(0.5, abs=2e-3)
    assert event_start(from_spec("pothole:0.04:0.5:20:3:0.8")) == pytest.approx(0.8, abs=2e-3)
    assert event_start(from_spec("iso8608:C:20:2:1")) is None
