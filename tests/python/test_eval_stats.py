"""Confidence intervals of the sweep statistics (plant_sim.evaluation.stats)."""
import math

import numpy as np
import pytest

from plant_sim.evaluation import stats


def test_wilson_interval_matches_its_closed_form_values():
    lo, hi = stats.share_ci(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)          # 1.96^2 / (10 + 1.96^2)
    lo, hi = stats.share_ci(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert stats.share_ci(0, 0) == [None, None]


def test_quantile_interval_covers_the_true_quantile_at_its_level():
    """Drawn samples of a known distribution: the interval holds the true p95 in >= 95 % of them."""
    rng = np.random.default_rng(1)
    true_p95 = -math.log(0.05)                         # exponential(1)
    hits, trials = 0, 400
    for _ in range(trials):
        lo, hi = stats.quantile_ci(list(rng.exponential(size=300)), 95)
        hits += lo <= true_p95 <= hi
    assert hits / trials >= 0.93                       # 95 % nominal, minus the binomial's spread


def test_quantile_interval_stays_open_when_the_sample_is_too_small():
    lo, hi = stats.quantile_ci([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0], 99)
    assert lo is not None and hi is None


def test_a_case_without_a_finite_error_counts_as_infinite():
    v = [float(i) for i in range(90)] + [None] * 10       # 10 % of the cases diverged
    assert stats._pct(v, 95) == math.inf
    # rank 90 of 100 (binomial(100, 0.95) has < 2.5 % below 90): the lower bound is still finite
    assert stats.quantile_ci(v, 95) == [89.0, math.inf]
    # ranks 40 and 61 of 100: binomial(100, 0.5) has < 2.5 % below 40 and <= 2.5 % above 60
    assert stats.quantile_ci(v, 50) == [39.0, 60.0]
