"""Action selection of one agent: eps-greedy, CoSh and NASh (MODEL.md, Transfer).

``register_jitable``: plain Python on the reference path, compiled inline on the fast path.
The transfer spec is the named record :class:`TransferSpec`; the kernels reach :func:`select`
through ``dribble.protocol.transfer_select``.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from numba.extending import overload, register_jitable

from dribble import protocol

NONE, COSH, NASH = 0, 1, 2
PERTURB, SOFTMAX = 0, 1
GAUSSIAN, EPS_GREEDY = 0, 1


class TransferSpec(NamedTuple):
    """mode (NONE, COSH, NASH); NASh's spread rho in action bins; NASh's source branch (PERTURB,
    SOFTMAX); the own branch of CoSh and NASh (GAUSSIAN, EPS_GREEDY)."""

    mode: int
    spread: float
    source_branch: int
    own_branch: int


@register_jitable
def greedy(q, n):
    """Index of the largest value; ties go to the lowest index."""
    best = 0
    for a in range(1, n):
        if q[a] > q[best]:
            best = a
    return best


@register_jitable
def clip_index(i, n):
    if i < 0:
        return 0
    if i > n - 1:
        return n - 1
    return i


@register_jitable
def round_index(x, n):
    return clip_index(int(math.floor(x + 0.5)), n)


@register_jitable
def eps_greedy(q, n, eps, rng):
    if rng.random() < eps:
        return min(int(rng.random() * n), n - 1)
    return greedy(q, n)


@register_jitable
def softmax_gaussian(src, sd, n, rng):
    """The paper's form: sample an index with weights N(a; src, sd^2) over the n bins."""
    if sd <= 0.0:
        return src
    total = 0.0
    for a in range(n):
        d = (a - src) / sd
        total += math.exp(-0.5 * d * d)
    u = rng.random() * total
    acc = 0.0
    for a in range(n):
        d = (a - src) / sd
        acc += math.exp(-0.5 * d * d)
        if u < acc:
            return a
    return n - 1


@register_jitable
def select(t, q, n, src, eps, beta, first, rng):
    """One agent's action index; ``src`` is the source's index, beta the sharing probability."""
    mode = t.mode
    if mode == NONE or first:  # the first action of an episode is eps-greedy
        return eps_greedy(q, n, eps, rng)
    if rng.random() < beta:
        if mode == COSH:
            return src
        sd = t.spread * (1.0 - beta)
        if t.source_branch == SOFTMAX:
            return softmax_gaussian(src, sd, n, rng)
        return round_index(src + sd * rng.standard_normal(), n)
    if t.own_branch == GAUSSIAN:  # the own branch explores around the greedy action
        return round_index(greedy(q, n) + beta * rng.standard_normal(), n)
    return eps_greedy(q, n, eps, rng)


@overload(protocol.transfer_select)
def _transfer_select(t, q, n, src, eps, beta, first, rng):
    if protocol.is_record(t, TransferSpec):
        return select
