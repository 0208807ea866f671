"""The statistics of honest protocols: paired t-intervals, win counts, effective sample sizes.

Analytic cases only: differences with a known mean and spread, AR(1) series with a known
integrated autocorrelation time, chi-square bands with known quantiles.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from fusionkit.eval.consistency import (
    effective_sample_size,
    integrated_autocorr_time,
    mean_band,
    nees_check,
)
from fusionkit.study.paired import paired_difference


def test_paired_difference_is_the_t_interval_of_the_differences() -> None:
    base = [2.0, 3.0, 5.0, 4.0, 6.0]
    var = [1.5, 3.5, 4.0, 3.0, 5.5]  # d = -0.5, 0.5, -1, -1, -0.5
    r = paired_difference(var, base)
    d = np.array(var) - np.array(base)
    half = stats.t.ppf(0.975, 4) * d.std(ddof=1) / math.sqrt(5)
    assert r["n"] == 5 and r["mean"] == pytest.approx(-0.5)
    assert r["ci_low"] == pytest.approx(-0.5 - half) and r["ci_high"] == pytest.approx(-0.5 + half)
    assert (r["wins"], r["losses"], r["ties"]) == (4, 1, 0)
    assert not r["identical"]


def test_a_constant_shift_has_a_zero_width_interval_and_wins_everywhere() -> None:
    r = paired_difference([1.0, 2.0, 3.0], [1.25, 2.25, 3.25])
    assert r["mean"] == pytest.approx(-0.25) and r["std"] == pytest.approx(0.0, abs=1e-15)
    assert r["ci_low"] == pytest.approx(r["ci_high"]) and r["wins"] == 3


def test_identical_results_are_flagged_and_missing_units_dropped() -> None:
    r = paired_difference([1.0, None, 3.0, float("nan")], [1.0, 2.0, 3.0, 4.0])
    assert r["n"] == 2 and r["identical"] and r["ties"] == 2 and r["wins"] == 0
    one = paired_difference([1.0], [2.0])
    assert one["n"] == 1 and one["ci_low"] is None and one["wins"] == 1
    with pytest.raises(ValueError):
        paired_difference([1.0], [1.0, 2.0])


def test_the_interval_covers_the_true_mean_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(2000):
        d = rng.normal(0.3, 1.0, 8)
        r = paired_difference(list(d), [0.0] * 8)
        hits += r["ci_low"] <= 0.3 <= r["ci_high"]
    assert 0.935 < hits / 2000 < 0.965


def _ar1(phi: float, n: int, seed: int) -> np.ndarray:
    from scipy.signal import lfilter

    w = np.random.default_rng(seed).standard_normal(n) * math.sqrt(1 - phi * phi)
    return lfilter([1.0], [1.0, -phi], w)


def test_integrated_autocorrelation_time_of_ar1() -> None:
    # rho_k = phi^k: tau = 1 + 2 sum_k phi^k = (1 + phi) / (1 - phi) = 9 for phi = 0.8 (Sokal's
    # window, lag 5 tau = 45, leaves out 2 * 0.8^46 / 0.2 ~ 4e-4 of it)
    x = _ar1(0.8, 200_000, 1)
    expected = (1 + 0.8) / (1 - 0.8)
    assert integrated_autocorr_time([x]) == pytest.approx(expected, rel=0.04)
    assert integrated_autocorr_time([np.random.default_rng(2).standard_normal(50_000)]) < 1.05
    # segments pool: ten pieces of the series give the same tau, and n_eff counts every piece
    pieces = np.array_split(x[:20_000], 10)
    assert integrated_autocorr_time(pieces) == pytest.approx(expected, rel=0.1)
    assert effective_sample_size(pieces) == pytest.approx(20_000 / integrated_autocorr_time(pieces))


def test_mean_band_is_the_chi_square_band_of_a_mean() -> None:
    lo, hi = mean_band(3, 1.0)
    assert (lo, hi) == pytest.approx((stats.chi2.ppf(0.025, 3), stats.chi2.ppf(0.975, 3)))
    lo, hi = mean_band(3, 10_000.0)  # large n: 3 +- 1.96 sqrt(2 * 3 / n)
    assert lo == pytest.approx(3 - 1.96 * math.sqrt(6 / 10_000), abs=2e-3)
    assert hi == pytest.approx(3 + 1.96 * math.sqrt(6 / 10_000), abs=2e-3)


def test_nees_check_passes_correlated_consistent_errors_and_fails_a_scaled_covariance() -> None:
    # errors: AR(1) per axis (phi = 0.95, tau ~ 20 epochs), unit variance, sigmas 1
    e = np.column_stack([_ar1(0.95, 3000, s) for s in (11, 12, 13)])
    nees = np.sum(e**2, axis=1)
    ok = nees_check([nees], 3)
    assert ok["inside"] and ok["n_eff"] < 300  # far fewer independent samples than epochs
    # the naive band of 3000 independent epochs is far narrower than this series supports
    naive = mean_band(3, 3000.0)
    assert naive[1] - naive[0] < 0.3 * (ok["band"][1] - ok["band"][0])
    # a covariance 2x too small (sigmas / sqrt 2) doubles the NEES: outside, and so is 0.5x
    assert not nees_check([2.0 * nees], 3)["inside"]
    assert not nees_check([0.5 * nees], 3)["inside"]
    # per-epoch inside fraction: ~95 % for the consistent series
    lo, hi = ok["inside_fraction_band"]
    assert lo < ok["inside_fraction"] < hi
