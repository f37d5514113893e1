"""Per-episode measures (MODEL.md, Measures) from the raw statistics of either path.

Raw statistics per episode (``dribble.protocol.STATS``): steps, fault steps, the three reward
sums, the termination code, and the agent (1-3) whose update went non-finite (0 when none).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .interfaces import TERMINATIONS
from .protocol import BAD_AGENT, FAULTS, N_STATS, R_TH, R_X, R_Y, STATS, STEPS, TERM  # noqa: F401


def fitness(t_dp, pct_t_fs, t_dp_max: float):
    """The paper's printed global fitness F = 1/2 [(1 - t_DP / t_DP,max) + %t_FS / 100] (eq. 1)."""
    return 0.5 * ((1.0 - np.asarray(t_dp) / t_dp_max) + np.asarray(pct_t_fs) / 100.0)


CATEGORICAL_MEASURES = ("termination",)  # the measures that are categories by meaning (a closed set)


def episode_measures(stats: np.ndarray, dt: float, report_speedup: float, t_dp_max: float) -> pd.DataFrame:
    """One row per episode: t_DP (s), %t_FS (ground truth), mean reward per agent, F, steps, reason."""
    steps = stats[:, STEPS]
    t_dp = steps * dt / report_speedup
    pct = 100.0 * stats[:, FAULTS] / steps
    return pd.DataFrame({
        "episode": np.arange(1, len(stats) + 1, dtype=np.int64),
        "t_dp": t_dp,
        "pct_t_fs": pct,
        "reward_x": stats[:, R_X] / steps,
        "reward_y": stats[:, R_Y] / steps,
        "reward_theta": stats[:, R_TH] / steps,
        "fitness": fitness(t_dp, pct, t_dp_max),
        "steps": steps.astype(np.int64),
        "termination": pd.Categorical([TERMINATIONS[int(c)] for c in stats[:, TERM]], categories=TERMINATIONS),
    })


FINAL_WINDOW_START = 0.7


def final_window(episodes: int, start: float = FINAL_WINDOW_START) -> tuple[int, int]:
    """First and last episode of a run's final window: ceil(0.7 K) .. K, the original's own
    indexing (1400..2000, 601 episodes, for K = 2000; MODEL.md, Measures)."""
    return math.ceil(start * episodes), int(episodes)


# -- the paper's best-run rule: a run's score, and the pick among scores (a job's, the report's) ------
def best_run_score(train: pd.DataFrame, episodes: int, window_start: float = FINAL_WINDOW_START) -> float:
    """Sum of the three agents' mean rewards over the final window (the paper's best-run rule)."""
    late = train[train["episode"] >= final_window(episodes, window_start)[0]]
    return float(late[list(REWARDS)].mean().sum())


REWARDS = ("reward_x", "reward_y", "reward_theta")


def run_means(rows: pd.DataFrame, names) -> pd.DataFrame:
    """Each run's mean of each column in ``names`` (index: run, ascending), bit for bit ``g[name].mean()`` of
    its rows ``g``: when every run has as many rows, each mean is its run's rows summed along one
    contiguous row of a runs x rows array, as the run's own column sums them; otherwise run by run."""
    runs = rows["run"].to_numpy()
    numbers, counts = np.unique(runs, return_counts=True)
    if len(numbers) and (counts == counts[0]).all():
        order = np.argsort(runs, kind="stable")  # a run's rows together, in their order
        m = int(counts[0])
        return pd.DataFrame({c: np.ascontiguousarray(rows[c].to_numpy(dtype=float)[order].reshape(len(numbers), m))
                             .sum(axis=1) / m for c in names}, index=pd.Index(numbers.astype(int), name="run"))
    return pd.DataFrame({c: {int(r): g[c].mean() for r, g in rows.groupby("run", sort=True)} for c in names},
                        columns=list(names), dtype=float).rename_axis("run")


def best_run_scores(train: pd.DataFrame, episodes: int, window_start: float = FINAL_WINDOW_START) -> pd.Series:
    """:func:`best_run_score` of each run of ``train`` (column ``run``), by run ascending, bit for bit
    (:func:`run_means` of the three rewards over the final window, summed as the frame sums them)."""
    late = train[train["episode"] >= final_window(episodes, window_start)[0]]
    means = run_means(late, REWARDS)
    score = (means["reward_x"] + means["reward_y"] + means["reward_theta"]).to_numpy()
    return pd.Series(score, index=means.index.rename(None), dtype=float)


def group_best(scores: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """The position of the best run of each group (a row of positions into ``scores``, ascending) by the
    paper's rule: the highest score, the first (lowest run) of equal ones, as ``max()`` picks."""
    groups = np.atleast_2d(np.asarray(groups, dtype=np.int64))
    return groups[np.arange(len(groups)), np.argmax(np.asarray(scores, dtype=float)[groups], axis=1)]


def best_run(scores: dict[int, float] | pd.Series) -> int:
    """The best run of ``scores`` (by run) by :func:`group_best`: the rule a job picks the run it tests
    by, and the report its Table 2 rows."""
    runs = sorted(int(r) for r in scores.keys())
    return runs[int(group_best(np.array([scores[r] for r in runs], dtype=float), np.arange(len(runs)))[0])]


def learning_summary(train: pd.DataFrame, episodes: int, early_fraction: float = 0.05,
                     window_start: float = FINAL_WINDOW_START) -> dict[str, dict[str, float]]:
    """Has the learner learned? The first 5 % of the K episodes (1-100 of 2000) against the final
    window (:func:`final_window`, 1400-2000), pooled over runs: mean t_DP, mean %t_FS, the
    fraction of episodes that reached the goal, and the spread of that fraction between runs."""
    early_end = max(1, round(early_fraction * episodes))
    out = {}
    for name, rows in (("early", train[train["episode"] <= early_end]),
                       ("late", train[train["episode"] >= final_window(episodes, window_start)[0]])):
        goal = rows["termination"] == "goal"
        per_run = goal.groupby(rows["run"]).mean() if "run" in rows else goal.mean()
        out[name] = {"first": int(rows["episode"].min()), "last": int(rows["episode"].max()),
                     "t_dp": float(rows["t_dp"].mean()), "pct_t_fs": float(rows["pct_t_fs"].mean()),
                     "goal": float(goal.mean()),
                     "goal_runs_min": float(np.min(per_run)), "goal_runs_max": float(np.max(per_run))}
    return out
