"""The lazy trace update against the eager one, run for run, at full length.

``learner.trace_update=lazy`` is the same algorithm as the eager update in exact arithmetic, with
other roundings (``dribble_plugins.learners.sarsa``). Its tables agree with the eager update's to
about 1e-11 relative, so a greedy choice flips only where two actions' values tie to that
precision. This checks what that means for results: each configuration trains the same runs with
both updates (same seeds, same streams) and compares every run's final-window means (episodes
1400-2000) of t_DP, %t_FS and the goal share. The paired differences must be within 2 SE of zero.
With one-hot features most runs must also be identical episode for episode (measured: all 100 of
DL zeros). With RBF features a choice flips within the first hundred episodes of every run: the
27 active features of a state sum many entries, so actions whose values tie exactly under one
update (untouched entries, equal shares) differ by a rounding under the other, and the greedy
tie-break goes the other way; those runs are compared statistically only.
Deselected by default (about three minutes on one core); run with ``pytest -m regression``.
"""
from __future__ import annotations

import numpy as np
import pytest

from dribble.measures import episode_measures, final_window
from dribble.runner import build, choose_engine, train

pytestmark = pytest.mark.regression

NASH = ["transfer=nash", "q_init=optimistic", "simulator.noise=0.1"]
CASES = {  # name: (overrides, runs, share of runs that must be identical)
    "dl_zeros": (["q_init=zeros", "simulator.noise=0.05"], 100, 0.8),
    "nash_optimistic": (NASH, 100, 0.8),
    "paper_dl": (["profile=paper", "simulator.noise=0.05"], 20, 0.0),  # RBF features, traces reset each episode
}


def final_means(cfg, runs: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Per run: final-window (t_DP, %t_FS, goal share), and the raw statistics."""
    p = build(cfg)
    fast = choose_engine(p, "fast")
    lo, _ = final_window(int(cfg.learner.episodes))
    means, raw = [], []
    for run in range(runs):
        stats = train(p, fast, int(cfg.seed), run, 500)
        df = episode_measures(stats, p.simulator.dt, p.simulator.report_speedup, cfg.fitness.t_dp_max)
        late = df[df["episode"] >= lo]
        means.append([late["t_dp"].mean(), late["pct_t_fs"].mean(), (late["termination"] == "goal").mean()])
        raw.append(stats)
    return np.array(means), raw


@pytest.mark.parametrize("case", CASES)
def test_lazy_update_gives_the_eager_update_results(compose_config, case):
    overrides, runs, identical_share = CASES[case]
    eager, eager_raw = final_means(compose_config(*overrides, "learner.trace_update=eager"), runs)
    lazy, lazy_raw = final_means(compose_config(*overrides, "learner.trace_update=lazy"), runs)
    identical = sum(np.array_equal(a, b) for a, b in zip(eager_raw, lazy_raw))
    assert identical >= identical_share * runs, f"only {identical} of {runs} runs identical"
    d = lazy - eager
    se = d.std(axis=0, ddof=1) / np.sqrt(runs)
    assert (np.abs(d.mean(axis=0)) <= 2 * se).all(), (d.mean(axis=0), se)
