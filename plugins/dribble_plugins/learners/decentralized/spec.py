"""What the decentralized learner's kernel runs on: the named record :class:`Agents`.

One record holds the three agents of a run: the features, the Q tables ``W`` (3, n_features,
n_actions), the action grids, who drives each speed (:data:`RL`, :data:`SOURCE`, :data:`ALIGN`),
the transfer and source specs, the SARSA parameters, the sparse traces, and the buffers of the
current and the next choice (two slots, ``slot[0]`` is the current one).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...selection import TransferSpec
from ...sources import LinearSpec
from .. import sarsa
from ..features import FeatureSpec

RL, SOURCE, ALIGN = 0, 1, 2  # who drives an agent's speed


class Agents(NamedTuple):
    features: FeatureSpec
    W: np.ndarray  # (3, n_features, n_max) Q tables
    grids: np.ndarray  # (3, n_max) speeds of each action
    n_actions: np.ndarray  # (3,) int64
    lo: np.ndarray  # (3,) first speed of each grid
    hi: np.ndarray  # (3,) last speed
    step: np.ndarray  # (3,) spacing
    drivers: np.ndarray  # (3,) int64: RL, SOURCE or ALIGN
    rho_only: np.ndarray  # (3,) bool: look the table up at (rho, 0, 0)
    use_source: bool
    transfer: TransferSpec
    source: LinearSpec
    sarsa: sarsa.Params
    traces: sarsa.Traces
    # the current and the next choice (slot 0 or 1)
    acts: np.ndarray  # (2, 3) int64 action indices (-1: the alignment controller)
    speeds: np.ndarray  # (2, 3)
    fidx: np.ndarray  # (2, 3, k_max) int64 active features
    fval: np.ndarray  # (2, 3, k_max)
    fk: np.ndarray  # (2, 3) int64 how many
    q: np.ndarray  # (3, n_max) the Q row of the last choice
    slot: np.ndarray  # (1,) int64 which slot is current
    work: np.ndarray  # (3, 3) a choice's working rows: source speeds, alignment speeds, lookup point


def buffers(k_max: int, n_max: int) -> dict[str, np.ndarray]:
    """Fresh choice buffers for :class:`Agents`."""
    return {"acts": np.zeros((2, 3), dtype=np.int64), "speeds": np.zeros((2, 3)),
            "fidx": np.zeros((2, 3, k_max), dtype=np.int64), "fval": np.zeros((2, 3, k_max)),
            "fk": np.zeros((2, 3), dtype=np.int64), "q": np.zeros((3, n_max)), "slot": np.zeros(1, dtype=np.int64),
            "work": np.zeros((3, 3))}
