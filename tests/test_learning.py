"""DL learns from scratch: the default job's learner, run at full length on 40 runs.

``dribble learner.episodes=2000 simulator.noise=0.05`` (the default job, which already has both
values) is held to the foundation's acceptance: over episodes 1401-2000 the mean %t_FS is far
below that of episodes 1-100, and most episodes reach the goal. Runs differ a lot (a few never
learn to dribble, most end at the goal in 60-100 % of their late episodes), so a 5-run mean moves
by about +-15 points (SD) of goal share between seeds: the check pools 40 runs, whose mean is good to
about +-5 points. Deselected by default (about 45 s on one core); run with ``pytest -m regression``.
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


def test_windows_are_the_acceptance_windows(learning):
    assert (learning["early"]["first"], learning["early"]["last"]) == (1, 100)
    assert (learning["late"]["first"], learning["late"]["last"]) == (1401, 2000)


def test_late_faults_are_far_below_early_faults(learning):
    assert learning["late"]["pct_t_fs"] < 0.6 * learning["early"]["pct_t_fs"], learning


def test_most_late_episodes_reach_the_goal(learning):
    assert learning["early"]["goal"] == 0.0, learning  # nothing is learned yet in episodes 1-100
    assert learning["late"]["goal"] > 0.5, learning


def test_late_episodes_last_until_the_goal(learning):
    # early episodes end by losing the ball within seconds; late ones dribble the 6 m
    assert learning["late"]["t_dp"] > 5 * learning["early"]["t_dp"], learning
