"""Statistics over runs: bootstrap confidence intervals, permutation tests and the runs a
comparison needs.

Everything is plain numpy, vectorised over resamples, and seeded (:data:`SEED`), so a report
drawn twice from the same table is identical. The choices, declared once here so that the
summary can state them:

- Confidence intervals: the percentile bootstrap (:data:`RESAMPLES` resamples, level
  :data:`LEVEL`). With a handful of samples it is known to be narrow (a 95 % interval of the
  mean of 5 normal values covers the true mean about 88 % of the time); the summary says how
  many samples each interval rests on.
- Orderings: a one-sided permutation test of Welch's t statistic (studentised, so that it keeps
  its level when the two groups' variances differ), exact when the number of relabellings is at
  most :data:`RESAMPLES`, else over :data:`RESAMPLES` random relabellings with p = (1 + hits) /
  (1 + resamples). Paired differences: a sign-flip test of their mean.
- Samples that may be "never" (a run that does not reach a threshold) are +inf: the median and
  the ranks order them after every finite value; a mean or an SD of them is undefined (NaN).
- Runs needed: n per group = 2 (z_{1-alpha} + z_{power})^2 / d^2 for a one-sided two-sample
  comparison with standardised effect d (Cohen's d, pooled SD), (z_{1-alpha} + z_{power})^2 / d^2
  for a paired one; the normal approximation, which is optimistic for small n.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations, product
from statistics import NormalDist

import numpy as np

SEED = 0
RESAMPLES = 4000
LEVEL = 0.95
ALPHA = 0.05
POWER = 0.8


def z(p: float) -> float:
    """The standard normal quantile of p."""
    return NormalDist().inv_cdf(p)


@dataclass(frozen=True)
class Interval:
    """A statistic with its bootstrap confidence interval (NaN bounds: undefined) and the
    number of samples it rests on."""

    estimate: float
    lo: float
    hi: float
    n: int

    @property
    def defined(self) -> bool:
        return not (math.isnan(self.lo) or math.isnan(self.hi))

    def contains(self, value: float) -> bool:
        return self.defined and self.lo <= value <= self.hi

    @property
    def se(self) -> float:
        """The standard error the interval implies, (hi - lo) / (2 z_{0.975}) (inf when unbounded)."""
        if not self.defined:
            return float("nan")
        return (self.hi - self.lo) / (2 * z(0.5 + LEVEL / 2))


def _stat(samples: np.ndarray, statistic: str) -> np.ndarray:
    """The statistic along the last axis (mean, median)."""
    if statistic == "mean":
        with np.errstate(invalid="ignore"):
            return samples.mean(axis=-1)
    if statistic == "median":
        return np.median(samples, axis=-1)
    raise ValueError(f"statistic={statistic!r}: expected 'mean' or 'median'")


def resample(x: np.ndarray, resamples: int, rng: np.random.Generator) -> np.ndarray:
    """``resamples`` bootstrap samples of x (rows of a resamples x n array)."""
    return x[rng.integers(0, len(x), size=(resamples, len(x)))]


def _percentile(values: np.ndarray, level: float) -> tuple[float, float]:
    """Percentile interval of the resampled statistics; undefined (NaN) when more than the
    interval's tails of them are undefined (e.g. inf / inf)."""
    values = np.asarray(values, dtype=float)
    bad = np.isnan(values)
    if bad.mean() > 1 - level or bad.all():
        return float("nan"), float("nan")
    q = 100 * (1 - level) / 2
    kept = values[~bad]
    # no interpolation across an infinite value (inf - inf): take order statistics there
    method = "linear" if np.isfinite(kept).all() else "inverted_cdf"
    lo, hi = np.percentile(kept, [q, 100 - q], method=method)
    return float(lo), float(hi)


def bootstrap(x, statistic: str = "mean", resamples: int = RESAMPLES, level: float = LEVEL,
              seed: int = SEED) -> Interval:
    """Percentile bootstrap CI of the mean (or median) of x. One sample: the interval is that
    value; none: undefined."""
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return Interval(float("nan"), float("nan"), float("nan"), 0)
    est = float(_stat(x, statistic))
    if len(x) == 1:
        return Interval(est, est, est, 1)
    rng = np.random.default_rng(seed)
    lo, hi = _percentile(_stat(resample(x, resamples, rng), statistic), level)
    return Interval(est, lo, hi, len(x))


def bootstrap_means(matrix: np.ndarray, resamples: int = RESAMPLES, level: float = LEVEL,
                    seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """Per column of a samples x columns matrix (runs x episodes), the percentile bootstrap CI of
    the column's mean, resampling whole rows (runs) together: (lo, hi) arrays."""
    m = np.asarray(matrix, dtype=float)
    n = m.shape[0]
    if n < 2:
        return m.mean(axis=0), m.mean(axis=0)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, n, size=(resamples, n)) + n * np.arange(resamples)[:, None]
    counts = np.bincount(draws.ravel(), minlength=resamples * n).reshape(resamples, n)  # how often each run is drawn
    means = counts @ np.nan_to_num(m) / n
    q = 100 * (1 - level) / 2
    lo, hi = np.percentile(means, [q, 100 - q], axis=0)
    return lo, hi


def ratio(a, b, statistic: str = "mean", resamples: int = RESAMPLES, level: float = LEVEL,
          seed: int = SEED) -> Interval:
    """statistic(a) / statistic(b) with the percentile bootstrap CI, a and b resampled
    independently. With medians of times that may be +inf: finite / inf = 0, inf / finite = inf,
    inf / inf undefined."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) == 0 or len(b) == 0:
        return Interval(float("nan"), float("nan"), float("nan"), min(len(a), len(b)))
    with np.errstate(divide="ignore", invalid="ignore"):
        est = float(_stat(a, statistic) / _stat(b, statistic))
        rng = np.random.default_rng(seed)
        ra, rb = _stat(resample(a, resamples, rng), statistic), _stat(resample(b, resamples, rng), statistic)
        lo, hi = _percentile(ra / rb, level)
    return Interval(est, lo, hi, min(len(a), len(b)))


def difference(a, b, resamples: int = RESAMPLES, level: float = LEVEL, seed: int = SEED) -> Interval:
    """mean(a) - mean(b) with the percentile bootstrap CI, a and b resampled independently."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) == 0 or len(b) == 0:
        return Interval(float("nan"), float("nan"), float("nan"), min(len(a), len(b)))
    rng = np.random.default_rng(seed)
    with np.errstate(invalid="ignore"):
        d = resample(a, resamples, rng).mean(axis=1) - resample(b, resamples, rng).mean(axis=1)
        lo, hi = _percentile(d, level)
    return Interval(float(a.mean() - b.mean()), lo, hi, min(len(a), len(b)))


def paired_difference(d, resamples: int = RESAMPLES, level: float = LEVEL, seed: int = SEED) -> Interval:
    """The mean of paired differences with its percentile bootstrap CI."""
    return bootstrap(d, "mean", resamples, level, seed)


# -- tests ---------------------------------------------------------------------------------------
def welch_t(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Welch's t of mean(a) - mean(b) along the last axis; +-inf when both SDs are 0 and the
    means differ, 0 when nothing differs."""
    na, nb = a.shape[-1], b.shape[-1]
    diff = a.mean(axis=-1) - b.mean(axis=-1)
    va = a.var(axis=-1, ddof=1) if na > 1 else np.zeros_like(diff)
    vb = b.var(axis=-1, ddof=1) if nb > 1 else np.zeros_like(diff)
    se = np.sqrt(va / na + vb / nb)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = diff / se
    return np.where(se > 1e-12 * (np.abs(diff) + 1e-300), t, np.sign(diff) * np.where(diff == 0, 0.0, np.inf))


def _relabellings(n: int, k: int, resamples: int, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """Index arrays (rows) choosing which k of n pooled values form the first group: every
    choice when there are at most ``resamples`` of them (exact), else random ones."""
    if math.comb(n, k) <= resamples:
        first = np.array(list(combinations(range(n), k)), dtype=np.int64)
        rest = np.array([np.setdiff1d(np.arange(n), row) for row in first], dtype=np.int64)
        return np.concatenate([first, rest], axis=1), True
    return np.argsort(rng.random((resamples, n)), axis=1), False


def permutation_test(a, b, alternative: str = "less", statistic: str = "welch",
                     resamples: int = RESAMPLES, seed: int = SEED) -> float:
    """One-sided p-value of "a's mean is less (greater) than b's" by relabelling the pooled
    samples. ``statistic``: "welch" (Welch's t) or "mean" (the difference of means; use it on
    ranks for a rank test)."""
    if alternative not in ("less", "greater"):
        raise ValueError(f"alternative={alternative!r}: expected 'less' or 'greater'")
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) == 0 or len(b) == 0 or len(a) + len(b) < 3:
        return float("nan")
    sign = -1.0 if alternative == "less" else 1.0
    pooled = np.concatenate([a, b])
    idx, exact = _relabellings(len(pooled), len(a), resamples, np.random.default_rng(seed))
    perm = pooled[idx]

    def stat(x, y):
        return sign * (welch_t(x, y) if statistic == "welch" else x.mean(axis=-1) - y.mean(axis=-1))

    observed = float(stat(a, b))
    values = stat(perm[:, : len(a)], perm[:, len(a):])
    hits = int(np.sum(values >= observed - 1e-9 * max(1.0, abs(observed))))
    return hits / len(values) if exact else (1 + hits) / (1 + len(values))


def sign_flip_test(d, alternative: str = "less", resamples: int = RESAMPLES, seed: int = SEED) -> float:
    """One-sided p-value of "the mean of the paired differences d is below (above) 0", flipping
    each difference's sign; exact for up to log2(resamples) pairs."""
    d = np.asarray(d, dtype=float)
    if len(d) == 0:
        return float("nan")
    sign = -1.0 if alternative == "less" else 1.0
    if 2 ** len(d) <= resamples:
        signs, exact = np.array(list(product((1.0, -1.0), repeat=len(d)))), True
    else:
        signs, exact = np.random.default_rng(seed).choice((1.0, -1.0), size=(resamples, len(d))), False
    observed = sign * d.mean()
    values = sign * (signs * d).mean(axis=1)
    hits = int(np.sum(values >= observed - 1e-9 * max(1.0, abs(observed))))
    return hits / len(values) if exact else (1 + hits) / (1 + len(values))


def ranks(*groups) -> list[np.ndarray]:
    """Midranks of the pooled groups (+inf, "never", ranks after every finite value, tied)."""
    sizes = [len(g) for g in groups]
    pooled = np.concatenate([np.asarray(g, dtype=float) for g in groups])
    order = np.argsort(pooled, kind="stable")
    sorted_ = pooled[order]
    r = np.empty(len(pooled))
    _, start, count = np.unique(sorted_, return_index=True, return_counts=True)
    mid = start + (count + 1) / 2.0
    r[order] = np.repeat(mid, count)
    return np.split(r, np.cumsum(sizes)[:-1])


# -- effect size and runs needed ---------------------------------------------------------------
def cohens_d(a, b) -> float:
    """(mean(a) - mean(b)) / pooled SD; NaN when undefined, +-inf when the pooled SD is 0."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or len(b) < 2 or not (np.isfinite(a).all() and np.isfinite(b).all()):
        return float("nan")
    pooled = math.sqrt(((len(a) - 1) * a.var(ddof=1) + (len(b) - 1) * b.var(ddof=1)) / (len(a) + len(b) - 2))
    diff = float(a.mean() - b.mean())
    if pooled == 0:
        return 0.0 if diff == 0 else math.copysign(math.inf, diff)
    return diff / pooled


def paper_d(mean_a: float, sd_a: float, mean_b: float, sd_b: float) -> float:
    """Cohen's d from published means and SDs (equal group sizes)."""
    pooled = math.sqrt((sd_a ** 2 + sd_b ** 2) / 2)
    return (mean_a - mean_b) / pooled if pooled > 0 else float("nan")


def runs_needed(d: float, alpha: float = ALPHA, power: float = POWER, paired: bool = False) -> int | None:
    """Samples per group for a one-sided test at ``alpha`` to detect effect d with ``power``
    (normal approximation); None when d is 0 or undefined."""
    if d is None or math.isnan(d) or d == 0:
        return None
    if math.isinf(d):
        return 2
    k = (z(1 - alpha) + z(power)) ** 2 / d ** 2
    return max(2, math.ceil(k if paired else 2 * k))


def runs_to_decide_value(iv: Interval, paper: float, tolerance: float, power: float = POWER) -> int | None:
    """Samples at which a CI that shrinks as 1/sqrt(n) around the observed value would, with
    ``power``, either exclude the paper's value or fit inside paper +- tolerance; None when the
    interval is undefined or unbounded."""
    se = iv.se
    if not iv.defined or not math.isfinite(se) or se <= 0 or not math.isfinite(iv.estimate):
        return None
    k = z(0.5 + LEVEL / 2) + z(power)
    gap = abs(iv.estimate - paper)
    options = []
    if gap > 0:
        options.append(iv.n * (k * se / gap) ** 2)
    if gap < tolerance:
        options.append(iv.n * (k * se / (tolerance - gap)) ** 2)
    return max(iv.n + 1, math.ceil(min(options))) if options else None
