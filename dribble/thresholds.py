"""Learning-curve measures over runs: mean curves, final values, time to threshold, asymptote.

All functions take the training rows of one configuration (columns ``run``, ``episode`` and the
measure) and work on the curve averaged over runs, as the paper's figures do (MODEL.md, Measures).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .measures import FINAL_WINDOW_START, final_window, fitness  # a run's final value: its mean over ceil(0.7 K)..K


def mean_curve(train: pd.DataFrame, column: str, smooth: int = 1) -> pd.Series:
    """The measure averaged over runs at each episode, then a trailing ``smooth``-episode moving
    average kept only where the window is full (from episode ``smooth`` on), so neither a crossing
    nor an asymptote is read off the first few, noisy episodes. With fewer episodes than
    ``smooth`` the window shrinks to all of them."""
    return smoothed_curve(train.groupby("episode")[column].mean().sort_index(), smooth)


def smoothed_curve(curve: pd.Series, smooth: int = 1) -> pd.Series:
    """:func:`mean_curve` of a curve already averaged over runs (by episode, ascending)."""
    window = max(1, min(int(smooth), len(curve)))
    return curve.rolling(window).mean().dropna()


def _final_rows(train: pd.DataFrame, start: float) -> pd.DataFrame:
    return train[train["episode"] >= final_window(int(train["episode"].max()), start)[0]]


def final_value(train: pd.DataFrame, column: str, start: float = FINAL_WINDOW_START) -> float:
    """Mean over runs of each run's mean over its final window (episodes ceil(start * K)..K)."""
    late = _final_rows(train, start)
    return float(late.groupby("run")[column].mean().mean())


def final_spread(train: pd.DataFrame, column: str, start: float = FINAL_WINDOW_START) -> float:
    """SD over runs of each run's final value (0 for a single run)."""
    late = _final_rows(train, start)
    per_run = late.groupby("run")[column].mean()
    return float(per_run.std(ddof=1)) if len(per_run) > 1 else 0.0


def difference_in_se(a: pd.DataFrame, b: pd.DataFrame, column: str, start: float = FINAL_WINDOW_START) -> float:
    """(final value of a - final value of b) in standard errors of that difference (Welch),
    from the per-run final values; NaN when either has fewer than two runs."""
    def per_run(df):
        return _final_rows(df, start).groupby("run")[column].mean()

    ra, rb = per_run(a), per_run(b)
    if len(ra) < 2 or len(rb) < 2:
        return float("nan")
    se = np.sqrt(ra.var(ddof=1) / len(ra) + rb.var(ddof=1) / len(rb))
    diff = ra.mean() - rb.mean()
    if se == 0:
        return 0.0 if diff == 0 else float(np.sign(diff) * np.inf)
    return float(diff / se)


# -- the global fitness and its time to threshold, as the authors computed them (MODEL.md) ---------
CROSSINGS = ("after_peak", "first")  # fitness.crossing


def resolve_t_max(t_max, t_curves) -> float:
    """t_DP,max of eq. (1): ``"compared"``, the largest value of the (smoothed) t_DP curves compared
    (the authors' Figure 5: the largest smoothed t over its three curves), or a number."""
    if isinstance(t_max, str):
        if t_max != "compared":
            raise ValueError(f"t_max={t_max!r}: expected 'compared' or a positive number of seconds")
        peaks = [float(np.max(c)) for c in t_curves if np.size(c)]
        if not peaks:
            raise ValueError("t_max='compared': no t_DP curve to compare")
        return max(peaks)
    value = float(t_max)
    if not (value > 0 and np.isfinite(value)):
        raise ValueError(f"t_max={t_max!r}: expected 'compared' or a positive number of seconds")
    return value


def crossings(f, threshold: float, crossing: str = "after_peak") -> np.ndarray:
    """The episode (1-based) at which each row of ``f`` (F curves, one value per episode) reaches
    ``threshold`` from above, F being a quantity to minimise: ``after_peak``, the first episode at or
    after the curve's highest F (its first maximum) with F <= threshold, as the authors timed
    Figure 5; ``first``, the first episode with F <= threshold. +inf where the curve never does.
    An episode without a value (NaN: a moving average's first, incomplete windows) is neither the
    peak nor a crossing."""
    if crossing not in CROSSINGS:
        raise ValueError(f"crossing={crossing!r}: expected one of {', '.join(CROSSINGS)}")
    f = np.atleast_2d(np.asarray(f, dtype=float))
    valid = ~np.isnan(f)
    hit = valid & (f <= threshold)
    if crossing == "after_peak":
        peak = np.argmax(np.where(valid, f, -np.inf), axis=1)
        hit &= np.arange(f.shape[1])[None, :] >= peak[:, None]
    return np.where(hit.any(axis=1), hit.argmax(axis=1) + 1.0, np.inf)


def time_to_threshold(curves, threshold: float = 0.12, *, t_max="compared", crossing: str = "after_peak",
                      smooth: bool = False, span: float = 0.05) -> dict:
    """The episode at which each method's global fitness F reaches ``threshold``, by the authors' rules.

    ``curves``: ``{name: (t_dp, pct_t_fs)}``, the mean curves of the methods compared, one value per
    episode from episode 1 (t_DP in any unit of time: F only sees t / t_max). ``smooth=True``
    smooths each curve with MATLAB's ``smooth(y, span, 'rloess')`` first (:func:`dribble.smoothing.rloess`);
    ``smooth=False`` takes curves already smoothed. F = 1/2 [(1 - t_DP / t_max) + %t_FS / 100] (eq. 1)
    with ``t_max="compared"``, the largest smoothed t_DP over all the curves given (or a number, in
    the unit of t_dp); the time is the first episode at or after the curve's highest F at which
    F <= threshold (``crossing="after_peak"``) or the first episode with F <= threshold
    (``crossing="first"``). Returns ``{name: episode, or None where F never reaches it}``.

    On the authors' own Figure 5 curves (``AAAI-15/Best.fig``) this gives the paper's 331, 1242 and 838
    episodes for NASh, DL and CoSh (README, "Time to threshold on curves of your own").
    """
    from .smoothing import rloess

    if not curves:
        return {}
    prepared = {}
    for name, pair in curves.items():
        try:
            t, pct = (np.asarray(v, dtype=float) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"curves[{name!r}]: expected a pair (t_dp, pct_t_fs) of equal-length sequences") from None
        if t.ndim != 1 or t.shape != pct.shape or not len(t):
            raise ValueError(f"curves[{name!r}]: expected a pair (t_dp, pct_t_fs) of equal-length 1-D sequences, "
                             f"got shapes {t.shape} and {pct.shape}")
        prepared[name] = (rloess(t, span), rloess(pct, span)) if smooth else (t, pct)
    top = resolve_t_max(t_max, [t for t, _ in prepared.values()])
    out = {}
    for name, (t, pct) in prepared.items():
        at = crossings(fitness(t, pct, top), threshold, crossing)[0]
        out[name] = int(at) if np.isfinite(at) else None
    return out


def settle_episode(curve: pd.Series, band: float = 0.1) -> int | None:
    """Where the asymptote begins: the first episode after which the smoothed curve stays within
    ``band`` of its range (max - min) around its last value. None when the last episodes still
    leave that band (the curve has not settled)."""
    if len(curve) < 2:
        return None
    tolerance = band * float(curve.max() - curve.min())
    outside = (curve - float(curve.iloc[-1])).abs() > tolerance
    if not outside.any():
        return int(curve.index[0])
    after = curve.index[curve.index > outside[outside].index.max()]
    return int(after[0]) if len(after) else None


def ratio(numerator: int | None, denominator: int | None) -> float:
    """numerator / denominator of two times to threshold; NaN when either never crossed."""
    if numerator is None or denominator is None or denominator == 0:
        return float("nan")
    return numerator / denominator


CURVE_COLUMNS = ("t_dp", "pct_t_fs", "reward_x", "reward_y", "reward_theta")  # what "identical runs" compares


def runs_digest(train: pd.DataFrame, columns=CURVE_COLUMNS) -> bytes | None:
    """A digest of the per-run numbers :func:`curves_identical` compares (their shape and values in
    (run, episode) order): two configurations whose digests are equal have identical runs. None when a
    value is NaN, which equals nothing."""
    import hashlib

    ordered = train if grid(train) is not None else train.sort_values(["run", "episode"])
    values = np.ascontiguousarray(ordered[list(columns)].to_numpy())
    if np.isnan(values).any():
        return None
    return hashlib.blake2b(repr((values.shape, values.dtype.str)).encode() + values.tobytes(), digest_size=20).digest()


def curves_identical(trains, columns=CURVE_COLUMNS) -> bool:
    """True when every configuration (at least two) produced exactly the same per-run numbers. ``trains``
    may be a generator: one configuration's rows are looked at at a time."""
    return digests_identical(runs_digest(train, columns) for train in trains)


def digests_identical(digests) -> bool:
    """True when there are at least two :func:`runs_digest` digests and all are the same one (None, a
    NaN's, equals nothing)."""
    digests = list(digests)
    return len(digests) >= 2 and None not in digests and len(set(digests)) == 1


# -- per run: the run-level values the statistics rest on -----------------------------------------
def run_values(train: pd.DataFrame, column: str, start: float = FINAL_WINDOW_START) -> pd.Series:
    """Each run's final value: its mean of ``column`` over its final window (index: run)."""
    return _final_rows(train, start).groupby("run")[column].mean()


def grid(train: pd.DataFrame) -> tuple[np.ndarray, np.ndarray] | None:
    """(runs, episodes) when the rows are every episode of every run, run by run in ascending order
    and each run's episodes in ascending order (how jobs write them and collections pool them): a
    column is then its runs x episodes matrix as it stands, with no pivot. None otherwise."""
    run, episode = train["run"].to_numpy(), train["episode"].to_numpy()
    if not len(run):
        return None
    k = int(np.argmax(run != run[0])) or len(run)  # the first run's rows
    if len(run) % k:
        return None
    runs, episodes = run.reshape(-1, k), episode.reshape(-1, k)
    if not ((runs == runs[:, :1]).all() and (episodes == episodes[:1]).all()
            and (np.diff(runs[:, 0]) > 0).all() and (np.diff(episodes[0]) > 0).all()):
        return None
    return runs[:, 0], episodes[0]


def run_level(train: pd.DataFrame) -> pd.DataFrame:
    """One row per run: its final-window mean of each measure and of the reward sum (the run-level
    values every mean over runs, its SE and CI rest on)."""
    late = _final_rows(train, FINAL_WINDOW_START)
    per_run = late.groupby("run")[["t_dp", "pct_t_fs", "reward_x", "reward_y", "reward_theta", "fitness"]].mean()
    return per_run.assign(reward_sum=per_run[["reward_x", "reward_y", "reward_theta"]].sum(axis=1))


def run_curves(train: pd.DataFrame, column: str) -> pd.DataFrame:
    """The measure as a runs x episodes frame (one row per run): the column reshaped when the rows are
    a complete grid (:func:`grid`), else pivoted (a missing episode is NaN)."""
    at = grid(train)
    if at is not None:  # the same frame as the pivot's, values and memory layout (C order, runs x episodes)
        runs, episodes = at
        values = np.ascontiguousarray(train[column].to_numpy().reshape(len(runs), len(episodes)))
        return pd.DataFrame(values, index=pd.Index(runs, name="run"), columns=pd.Index(episodes, name="episode"),
                            copy=False)
    try:
        return train.pivot(index="run", columns="episode", values=column).sort_index(axis=1)
    except ValueError:  # repeated (run, episode) rows: their mean
        return train.pivot_table(index="run", columns="episode", values=column, aggfunc="mean").sort_index(axis=1)


def episode_curves(train: pd.DataFrame, column: str) -> pd.DataFrame:
    """The measure as an episodes x runs frame (one column per run, episodes ascending), as the figures
    read it: :func:`run_curves`'s values transposed, in the pivot's memory layout (C order, episodes x
    runs) when the rows are a complete grid, else pivoted; runs without any value left out."""
    at = grid(train)
    if at is not None:
        runs, episodes = at
        values = np.ascontiguousarray(train[column].to_numpy().reshape(len(runs), len(episodes)).T)
        return pd.DataFrame(values, index=pd.Index(episodes, name="episode"), columns=pd.Index(runs, name="run"),
                            copy=False)
    try:
        return train.pivot(index="episode", columns="run", values=column).sort_index().dropna(axis=1, how="all")
    except ValueError:  # repeated (run, episode) rows: their mean
        return train.pivot_table(index="episode", columns="run", values=column, aggfunc="mean").sort_index()


def smooth_rows(values: np.ndarray, smooth: int) -> np.ndarray:
    """Trailing ``smooth``-episode moving average along the last axis, full windows only (as
    :func:`mean_curve`: column j is episodes j+1..j+smooth); with fewer episodes, all of them."""
    values = np.asarray(values, dtype=float)
    w = max(1, min(int(smooth), values.shape[-1]))
    c = np.cumsum(values, axis=-1)
    out = c[..., w - 1:].copy()
    out[..., 1:] -= c[..., : -w]
    return out / w


def settle_episodes(curves: np.ndarray, episodes: np.ndarray, band: float = 0.1) -> np.ndarray:
    """:func:`settle_episode` of each row of a curves x episodes array at once; +inf where a
    curve has not settled."""
    curves = np.asarray(curves, dtype=float)
    tolerance = band * (curves.max(axis=1) - curves.min(axis=1))
    outside = np.abs(curves - curves[:, -1:]) > tolerance[:, None]
    k = curves.shape[1]
    last_out = k - 1 - outside[:, ::-1].argmax(axis=1)  # last column outside the band
    at = np.where(outside.any(axis=1), last_out + 1, 0)
    result = np.full(len(curves), np.inf)
    ok = at < k
    result[ok] = np.asarray(episodes)[at[ok]]
    return result
