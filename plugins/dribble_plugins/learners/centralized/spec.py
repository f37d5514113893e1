"""What the centralized learner's kernel runs on: the named record :class:`Agents`.

One agent over the joint action: the features, the Q table ``W`` (1, n_features, n_joint), the
three action grids, the transfer and source specs, the SARSA parameters, the sparse traces, and
the buffers of the current and the next choice (two slots, ``slot[0]`` is the current one).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...selection import TransferSpec
from ...sources import LinearSpec
from .. import sarsa
from ..features import FeatureSpec


class Agents(NamedTuple):
    features: FeatureSpec
    W: np.ndarray  # (1, n_features, n_joint)
    grids: np.ndarray  # (3, n_max) speeds of each component's actions
    n_actions: np.ndarray  # (3,) int64
    lo: np.ndarray
    hi: np.ndarray
    step: np.ndarray
    use_source: bool
    transfer: TransferSpec
    source: LinearSpec
    sarsa: sarsa.Params
    traces: sarsa.Traces
    act: np.ndarray  # (2,) int64 joint action of each slot
    k: np.ndarray  # (2,) int64 active features
    fidx: np.ndarray  # (2, k_max) int64
    fval: np.ndarray  # (2, k_max)
    speeds: np.ndarray  # (2, 3)
    q: np.ndarray  # (n_joint,) the Q row of the last choice
    slot: np.ndarray  # (1,) int64
    work: np.ndarray  # (3,) a choice's working row: the source's speeds
    ind: np.ndarray  # (3,) int64 and their action indices


def buffers(k_max: int, n_joint: int) -> dict[str, np.ndarray]:
    return {"act": np.zeros(2, dtype=np.int64), "k": np.zeros(2, dtype=np.int64),
            "fidx": np.zeros((2, k_max), dtype=np.int64), "fval": np.zeros((2, k_max)), "speeds": np.zeros((2, 3)),
            "q": np.zeros(n_joint), "slot": np.zeros(1, dtype=np.int64),
            "work": np.zeros(3), "ind": np.zeros(3, dtype=np.int64)}
