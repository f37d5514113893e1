"""The floor of the decentralized kernel's design: the least work one learning step must do.

``python -m dribble.bench`` times this stripped kernel beside the real one, so the README can say
how close the product is to the limit of this design on a machine. A step here is the kinematic
world's decision period (the same compiled model: walk engine, ball, perception, rewards,
termination), then for each of the three agents one table lookup (the one-hot cell of the
observation, the greedy action of its row, an eps-greedy draw) and one update (SARSA(0): one
entry, no traces, no transfer, no source). Nothing else: no statistics but the step count, no
hooks, no records of choice buffers. It is a measuring stick, not a learner.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ...kernel_cache import cached
from ...simulators import model
from .. import features as feat


@cached
@njit(cache=True)
def run_floor(world, rng, fspec, W, grids, n_actions, eps, alpha, gamma):
    """``len(eps)`` episodes; returns the number of steps."""
    obs = np.zeros(3)
    r = np.zeros(3)
    speeds = np.zeros(3)
    cell = np.zeros(3, dtype=np.int64)
    act = np.zeros(3, dtype=np.int64)
    idx = np.zeros(1, dtype=np.int64)
    val = np.zeros(1)
    total = 0
    for e in range(len(eps)):
        model.reset_world(world.w, world.p, rng, world.g, obs)
        feat.features(fspec, obs, idx, val)  # the agents share the state: one cell for the three
        for i in range(3):
            cell[i] = idx[0]
            act[i] = _choose(W, i, cell[i], n_actions[i], eps[e], rng)
            speeds[i] = grids[i, act[i]]
        steps = 0
        while True:
            steps += 1
            code, fault = model.decision(world.w, speeds, world.p, rng, world.g, obs, r, steps)
            terminated, truncated = model.outcome(code)
            feat.features(fspec, obs, idx, val)
            for i in range(3):
                a2 = _choose(W, i, idx[0], n_actions[i], eps[e], rng)
                q = W[i, cell[i], act[i]]
                W[i, cell[i], act[i]] = q + alpha * (r[i] + gamma * W[i, idx[0], a2] - q)
                cell[i] = idx[0]
                act[i] = a2
                speeds[i] = grids[i, a2]
            if terminated or truncated:
                break
        total += steps
    return total


@cached
@njit(cache=True)
def _choose(W, i, s, n, eps, rng):
    if rng.random() < eps:
        return min(int(rng.random() * n), n - 1)
    best = 0
    for a in range(1, n):
        if W[i, s, a] > W[i, s, best]:
            best = a
    return best
