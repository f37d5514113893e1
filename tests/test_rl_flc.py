"""RL-FLC's vx table: learned on (rho, 0, 0), looked up in the test as the original's test did."""
from __future__ import annotations

import numpy as np
import pytest

from dribble.runner import build
from dribble_plugins.learners import features as feat


def rl_flc(compose_config, *overrides):
    p = build(compose_config("learner=rl_flc", "learner.episodes=5", *overrides))
    learner = p.learner
    learner.begin_run(np.random.default_rng(0))
    # a table learned in the 1-D case: only the rows with gamma and phi in their centre cells were
    # updated; there vx = 100 (the last action) is best, every other row keeps Q's initial zeros
    for rho in np.linspace(0.0, 600.0, 13):
        idx, val = np.zeros(learner.k_max, dtype=np.int64), np.zeros(learner.k_max)
        k = feat.features(learner.fspec, np.array([rho, 0.0, 0.0]), idx, val)
        learner.W[0, idx[:k], 16] = 1.0
    return learner


@pytest.mark.parametrize("lookup, misaligned_vx", [("full", 0.0), ("rho", 100.0)])
def test_the_test_looks_the_vx_table_up_at_the_observed_state(compose_config, lookup, misaligned_vx):
    learner = rl_flc(compose_config, f"learner.test_lookup={lookup}")
    aligned = learner.begin_episode(np.array([120.0, 2.0, -1.0]), 0.0, 0.0, learn=False)
    assert aligned[0] == 100.0
    # misaligned by 20 degrees: with the full lookup the row is all zeros, whose greedy choice is vx = 0
    misaligned = learner.begin_episode(np.array([120.0, 20.0, 0.0]), 0.0, 0.0, learn=False)
    assert misaligned[0] == misaligned_vx


def test_learning_always_uses_rho_alone(compose_config):
    learner = rl_flc(compose_config)  # test_lookup=full, the default
    assert learner.cfg.test_lookup == "full"
    speeds = learner.begin_episode(np.array([120.0, 20.0, 0.0]), 0.0, 0.0, learn=True)
    assert speeds[0] == 100.0
