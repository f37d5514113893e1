"""Per-episode measures and the summaries built on them, on hand-made statistics."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dribble.measures import best_run_score, episode_measures, learning_summary

GOAL, BALL_LOST = 1, 2


def test_episode_measures_by_hand():
    # 15 steps, 3 of them in fault, reward sums (-15, 30, 45), ended at the goal
    stats = np.array([[15, 3, -15.0, 30.0, 45.0, GOAL, 0]])
    row = episode_measures(stats, dt=0.2, report_speedup=1.5, t_dp_max=100.0).iloc[0]
    assert row.t_dp == pytest.approx(2.0)  # 15 * 0.2 / 1.5
    assert row.pct_t_fs == pytest.approx(20.0)
    assert (row.reward_x, row.reward_y, row.reward_theta) == pytest.approx((-1.0, 2.0, 3.0))
    assert row.fitness == pytest.approx(0.5 * ((1 - 2.0 / 100) + 0.2))
    assert row.termination == "goal"


def _train(goals_by_run: dict[int, list[bool]], pct: float = 10.0) -> pd.DataFrame:
    rows = []
    for run, goals in goals_by_run.items():
        for e, g in enumerate(goals, start=1):
            rows.append({"run": run, "episode": e, "t_dp": 60.0 if g else 3.0, "pct_t_fs": pct if g else 60.0,
                         "termination": "goal" if g else "ball_lost",
                         "reward_x": float(run), "reward_y": 0.0, "reward_theta": 0.0})
    return pd.DataFrame(rows)


def test_learning_summary_windows_and_goal_share():
    # K = 40: early = episodes 1-2 (5 %), late = episodes ceil(0.7 K) = 28 .. 40, the window of the scores
    run0 = [False] * 27 + [True] * 13          # every late episode at the goal
    run1 = [False] * 27 + [True] * 3 + [False] * 10  # 3 of its 13
    s = learning_summary(_train({0: run0, 1: run1}), episodes=40)
    assert (s["early"]["first"], s["early"]["last"]) == (1, 2)
    assert (s["late"]["first"], s["late"]["last"]) == (28, 40)
    assert s["early"]["goal"] == 0.0 and s["early"]["pct_t_fs"] == 60.0
    assert s["late"]["goal"] == pytest.approx(16 / 26)
    assert (s["late"]["goal_runs_min"], s["late"]["goal_runs_max"]) == (pytest.approx(3 / 13), 1.0)
    assert s["late"]["pct_t_fs"] == pytest.approx((16 * 10.0 + 10 * 60.0) / 26)
    assert s["late"]["t_dp"] == pytest.approx((16 * 60.0 + 10 * 3.0) / 26)


def test_the_final_window_is_the_originals_ceil_07_k_to_k():
    from dribble.measures import final_window

    assert final_window(2000) == (1400, 2000)  # 601 episodes, as the original's ceil(0.7 * K):K
    assert final_window(40) == (28, 40)
    assert final_window(7) == (5, 7)  # ceil(4.9)


def test_best_run_score_uses_the_final_window():
    train = _train({3: [False] * 10})
    train.loc[train.episode < 7, "reward_y"] = -100.0  # outside episodes >= 0.7 K: ignored
    assert best_run_score(train, episodes=10) == pytest.approx(3.0)


@pytest.mark.parametrize("irregular", [False, True])
def test_every_run_scored_at_once_is_each_run_scored_alone(irregular):
    """The report's scores of all runs at once are, bit for bit, the score a job ranks each run by."""
    from dribble.measures import best_run_scores

    rng = np.random.default_rng(3)
    runs, episodes = 7, 40
    train = pd.DataFrame({"run": np.repeat(np.arange(runs), episodes), "episode": np.tile(np.arange(1, episodes + 1), runs),
                          **{c: rng.normal(size=runs * episodes) * 1e3 for c in ("reward_x", "reward_y", "reward_theta")}})
    train = train.sample(frac=1.0, random_state=1).sort_values("run", kind="stable")  # a run's rows in any order
    if irregular:
        train = train.iloc[5:]  # one run short of final-window rows: scored run by run
    scores = best_run_scores(train, episodes)
    alone = {int(r): best_run_score(g, episodes) for r, g in train.groupby("run")}
    assert list(scores.index) == sorted(alone)
    assert [scores[r] for r in sorted(alone)] == [alone[r] for r in sorted(alone)]
