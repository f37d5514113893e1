"""DL learns from scratch: the default job's learner, run at full length on 40 runs.

``dribble learner.episodes=2000 simulator.noise=0.05`` (the default job, which already has both
values) is held to its acceptance: over the final window (episodes 1400-2000) at least two thirds
of the episodes reach the goal and the mean %t_FS is at least 8 points below 27.1 %, the figure of
the model before r_x's penalty took the original's least-squares form (and before the traces were
kept down to 1e-10). Runs differ a lot (per run, the late goal share spans 0-100 %), so the check
pools 40 runs; with seeds fixed the numbers are deterministic, and the bands below say how far they
may move before the change is more than run-to-run noise could explain.
Deselected by default (about 45 s on one core); run with ``pytest -m regression``.
"""
from __future__ import annotations

import pytest

from dribble.results import read_json

from test_regression import dribble  # the tests folder is on sys.path (rootdir conftest)

pytestmark = pytest.mark.regression
RUNS = 40


@pytest.fixture(scope="module")
def learning(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("learning")
    out = tmp / "dl"
    proc = dribble(tmp, "learner.episodes=2000", "simulator.noise=0.05", f"runs={RUNS}",
                   f"hydra.run.dir={out}", "store=null", "figures=false")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return read_json(out / "job.json")["learning"]


# Measured at seed 0 on these 40 runs: late goal share 0.768, late %t_FS 15.1, late t_DP 54.3 s.
# Per run the late goal share has an SD of 0.30 and the late %t_FS of 14 points (100 runs), so a
# 40-run mean has an SE of 0.047 and 2.2 points: the bands are the measured value +- 2 SE.
LATE_GOAL = (0.768, 2 * 0.047)
LATE_PCT_T_FS = (15.1, 2 * 2.2)


def test_windows_are_the_acceptance_windows(learning):
    assert (learning["early"]["first"], learning["early"]["last"]) == (1, 100)
    assert (learning["late"]["first"], learning["late"]["last"]) == (1400, 2000)  # ceil(0.7 K)..K


def test_late_faults_are_8_points_below_the_earlier_models(learning):
    assert learning["late"]["pct_t_fs"] <= 27.1 - 8.0, learning
    assert learning["late"]["pct_t_fs"] < 0.6 * learning["early"]["pct_t_fs"], learning
    value, band = LATE_PCT_T_FS
    assert abs(learning["late"]["pct_t_fs"] - value) <= band, learning


def test_two_thirds_of_late_episodes_reach_the_goal(learning):
    assert learning["early"]["goal"] == 0.0, learning  # nothing is learned yet in episodes 1-100
    assert learning["late"]["goal"] >= 2 / 3, learning
    value, band = LATE_GOAL
    assert abs(learning["late"]["goal"] - value) <= band, learning


def test_late_episodes_last_until_the_goal(learning):
    # early episodes end by losing the ball within seconds; late ones dribble the 6 m
    assert learning["late"]["t_dp"] > 5 * learning["early"]["t_dp"], learning
