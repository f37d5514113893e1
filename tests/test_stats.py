"""The statistics of the report on constructed data with known answers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from dribble import stats


def test_bootstrap_ci_covers_the_true_mean_at_about_the_nominal_rate():
    rng = np.random.default_rng(1)
    trials, n, mu = 400, 30, 3.0
    covered = sum(stats.bootstrap(rng.normal(mu, 2.0, n), resamples=1000, seed=k).contains(mu) for k in range(trials))
    # percentile bootstrap at n = 30: close to 95 % (binomial SD over 400 trials: 1.1 points)
    assert 0.90 <= covered / trials <= 0.98


def test_bootstrap_means_per_column_covers_each_columns_mean():
    rng = np.random.default_rng(2)
    trials, hits = 200, np.zeros(3)
    mu = np.array([0.0, 5.0, -2.0])
    for k in range(trials):
        lo, hi = stats.bootstrap_means(rng.normal(mu, 1.0, size=(40, 3)), resamples=1000, seed=k)
        hits += (lo <= mu) & (mu <= hi)
    assert np.all((0.89 <= hits / trials) & (hits / trials <= 0.99))


def test_permutation_test_rejects_at_about_alpha_under_the_null():
    rng = np.random.default_rng(3)
    trials = 400
    p = np.array([stats.permutation_test(rng.normal(0, 1, 12), rng.normal(0, 3, 12), "less", resamples=500, seed=k)
                  for k in range(trials)])
    assert 0.025 <= np.mean(p < 0.05) <= 0.08  # studentised: keeps its level with unequal variances


def test_permutation_test_detects_a_large_shift_in_its_direction_only():
    rng = np.random.default_rng(4)
    a, b = rng.normal(0, 1, 10), rng.normal(2, 1, 10)
    assert stats.permutation_test(a, b, "less") < 0.01
    assert stats.permutation_test(a, b, "greater") > 0.9


def test_exact_permutation_p_value_matches_scipy():
    scipy_stats = pytest.importorskip("scipy.stats")
    a, b = np.array([1.0, 2.5, 2.0, 4.0, 3.1]), np.array([3.0, 5.0, 4.5, 6.2, 3.9])

    def welch(x, y, axis):
        return stats.welch_t(np.moveaxis(x, axis, -1), np.moveaxis(y, axis, -1))

    ref = scipy_stats.permutation_test((a, b), welch, permutation_type="independent", alternative="less",
                                       vectorized=True).pvalue
    assert stats.permutation_test(a, b, "less") == pytest.approx(ref)  # C(10, 5) = 252 relabellings: exact


def test_bootstrap_matches_scipys_percentile_interval():
    scipy_stats = pytest.importorskip("scipy.stats")
    x = np.random.default_rng(5).gamma(2.0, 3.0, 40)
    ref = scipy_stats.bootstrap((x,), np.mean, method="percentile", n_resamples=20000, random_state=0)
    ours = stats.bootstrap(x, resamples=20000)
    assert ours.lo == pytest.approx(ref.confidence_interval.low, rel=0.03)
    assert ours.hi == pytest.approx(ref.confidence_interval.high, rel=0.03)


def test_bootstrap_is_reproducible_and_handles_small_samples():
    x = [1.0, 4.0, 2.0, 8.0]
    assert stats.bootstrap(x) == stats.bootstrap(x)
    one = stats.bootstrap([3.0])
    assert (one.estimate, one.lo, one.hi, one.n) == (3.0, 3.0, 3.0, 1)
    assert not stats.bootstrap([]).defined


def test_sign_flip_test_is_exact_for_few_pairs():
    # 4 differences, all negative: only the identity and no other of 16 sign patterns is as low
    assert stats.sign_flip_test([-1.0, -2.0, -3.0, -4.0], "less") == pytest.approx(1 / 16)
    assert stats.sign_flip_test([-1.0, -2.0, -3.0, -4.0], "greater") == pytest.approx(1.0)


def test_ranks_put_never_after_every_time_and_tie_it():
    a, b = stats.ranks([10.0, math.inf], [5.0, math.inf, 20.0])
    assert list(a) == [2.0, 4.5] and list(b) == [1.0, 4.5, 3.0]


def test_median_ratio_with_never():
    never = [math.inf] * 5
    iv = stats.ratio([100.0, 120.0, 90.0, 110.0, 95.0], never, statistic="median")
    assert (iv.estimate, iv.lo, iv.hi) == (0.0, 0.0, 0.0)
    assert not stats.ratio(never, never, statistic="median").defined
    iv = stats.ratio([10.0, 10.0, 10.0], [40.0, 40.0, 40.0], statistic="median")
    assert (iv.estimate, iv.lo, iv.hi) == (0.25, 0.25, 0.25)


def test_welch_t_and_cohens_d():
    a, b = np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0, 6.0])
    t = (2.0 - 4.0) / math.sqrt(1.0 / 3 + 4.0 / 3)
    assert float(stats.welch_t(a, b)) == pytest.approx(t)
    assert stats.cohens_d(a, b) == pytest.approx(-2.0 / math.sqrt(2.5))
    assert float(stats.welch_t(np.zeros(3), np.ones(3))) == -math.inf
    assert float(stats.welch_t(np.ones(3), np.ones(3))) == 0.0


def test_runs_needed_is_the_normal_approximation():
    # d = 0.5: 2 (1.645 + 0.842)^2 / 0.25 = 49.5 -> 50 per group
    assert stats.runs_needed(0.5) == 50
    assert stats.runs_needed(-0.5) == 50
    assert stats.runs_needed(0.5, paired=True) == 25
    assert stats.runs_needed(0.0) is None and stats.runs_needed(float("nan")) is None


def test_runs_to_decide_a_value_shrink_the_interval():
    iv = stats.Interval(0.30, 0.10, 0.50, 5)  # paper 0.266, factor-1.5 tolerance ~0.13
    n = stats.runs_to_decide_value(iv, 0.266, 0.133)
    assert n is not None and n > 5
    assert stats.runs_to_decide_value(stats.Interval(0.3, float("nan"), float("nan"), 5), 0.266, 0.1) is None
