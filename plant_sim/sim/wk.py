"""ISO 2631-1:1997 frequency weighting Wk (vertical whole-body vibration, seated/standing/recumbent
z-axis) from the standard's analog definition (Annex A), and the weighted RMS acceleration.

    H(s) = Hh(s) Hl(s) Ht(s) Hs(s)
    Hh = s^2 / (s^2 + w1 s / Q1 + w1^2)                      band limit, high pass   f1 = 0.4 Hz
    Hl = w2^2 / (s^2 + w2 s / Q2 + w2^2)                     band limit, low pass    f2 = 100 Hz
                                                             Q1 = Q2 = 1/sqrt(2)
    Ht = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)             acceleration-velocity transition
                                                             f3 = f4 = 12.5 Hz, Q4 = 0.63
    Hs = (s^2 + w5 s/Q5 + w5^2) / (s^2 + w6 s/Q6 + w6^2)    upward step (gain (f5/f6)^2 below,
                                                             1 above; f5 = 2.37 Hz, Q5 = 0.91,
                                                             f6 = 3.35 Hz, Q6 = 0.91)
    (Written with the (w6/w5)^2 factor some texts put on Hs, every value comes out 2.0x the
    standard's Table 3: the tabulated Wk peaks at 1.054 near 6.3 Hz, so that factor is not used.)

`weighted(a, fs)` applies the analog H exactly at the FFT bins of the zero-padded signal (no
bilinear warping near f2 = 100 Hz at fs = 1 kHz); `weighted_rms` is the standard's a_w.
Tested in tests/python/test_wk.py against the standard's tabulated Wk factors (Table 3).
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

F1, F2 = 0.4, 100.0
Q12 = 1.0 / math.sqrt(2.0)
F3, F4, Q4 = 12.5, 12.5, 0.63
F5, Q5, F6, Q6 = 2.37, 0.91, 3.35, 0.91

# ISO 2631-1:1997 Table 3, Wk weighting factors x 1000 at the one-third-octave mid-frequencies.
TABLE3_WK = {
    0.1: 31.2, 0.125: 48.6, 0.16: 79.0, 0.2: 121.0, 0.25: 182.0, 0.315: 263.0, 0.4: 352.0,
    0.5: 418.0, 0.63: 459.0, 0.8: 477.0, 1.0: 482.0, 1.25: 484.0, 1.6: 494.0, 2.0: 531.0,
    2.5: 631.0, 3.15: 804.0, 4.0: 967.0, 5.0: 1039.0, 6.3: 1054.0, 8.0: 1036.0, 10.0: 988.0,
    12.5: 902.0, 16.0: 768.0, 20.0: 636.0, 25.0: 513.0, 31.5: 405.0, 40.0: 314.0, 50.0: 246.0,
    63.0: 186.0, 80.0: 132.0, 100.0: 88.7,
}


def response(f: npt.ArrayLike) -> np.ndarray:
    """Complex Wk response at frequencies f (Hz, array or scalar)."""
    s = 2j * math.pi * np.asarray(f, float)
    w1, w2, w3, w4, w5, w6 = (2 * math.pi * x for x in (F1, F2, F3, F4, F5, F6))
    with np.errstate(divide="ignore", invalid="ignore"):
        hh = s ** 2 / (s ** 2 + w1 * s / Q12 + w1 ** 2)
        hl = w2 ** 2 / (s ** 2 + w2 * s / Q12 + w2 ** 2)
        ht = (1 + s / w3) / (1 + s / (Q4 * w4) + (s / w4) ** 2)
        hs = (s ** 2 + w5 * s / Q5 + w5 ** 2) / (s ** 2 + w6 * s / Q6 + w6 ** 2)
    return hh * hl * ht * hs


def analog_tf() -> tuple[np.ndarray, np.ndarray]:
    """(num, den) polynomial coefficients in s (highest power first) of H(s)."""
    w1, w2, w3, w4, w5, w6 = (2 * math.pi * x for x in (F1, F2, F3, F4, F5, F6))
    num = np.polymul(np.polymul([1, 0, 0], [w2 ** 2]),
                     np.polymul([1 / w3, 1], [1, w5 / Q5, w5 ** 2]))
    den = np.polymul(np.polymul([1, w1 / Q12, w1 ** 2], [1, w2 / Q12, w2 ** 2]),
                     np.polymul([1 / w4 ** 2, 1 / (Q4 * w4), 1], [1, w6 / Q6, w6 ** 2]))
    return num, den


def weighted(a: npt.ArrayLike, fs: float) -> np.ndarray:
    """Wk-weighted acceleration (same length as a): the analog weighting applied per FFT bin of
    the signal zero-padded to twice its length (linear, not circular, filtering)."""
    a = np.asarray(a, float)
    n = len(a)
    nfft = 1 << int(math.ceil(math.log2(max(2 * n, 2))))
    A = np.fft.rfft(a, nfft)
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    H = response(f)
    H[0] = 0.0
    return np.fft.irfft(A * H, nfft)[:n]


def weighted_rms(a: npt.ArrayLike, fs: float) -> float:
    """a_w of ISO 2631-1 (m/s^2): RMS of the Wk-weighted acceleration."""
    aw = weighted(a, fs)
    return float(np.sqrt(np.mean(aw * aw))) if len(aw) else math.nan
