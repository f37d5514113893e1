"""SARSA(lambda) with replacing traces over linear features (Sutton & Barto, 2nd ed., 12.7).

Per agent i, after the transition (s, a) -> r, (s', a'):

    delta   = r + gamma * Q(s', a') - Q(s, a)       (Q(s', a') = 0 for a textbook terminal s')
    e(s, a) = phi(s)                                 (replacing; other actions of s untouched)
    W      += alpha * delta * e
    e      *= gamma * lambda,  then e < cutoff -> 0

The terminal rule is :func:`bootstraps`: the original bootstraps on the terminal state too
(``bootstrap_terminal``); the textbook takes Q(s', a') = 0 there. A time limit is no terminal state.

With one-hot features phi(s) is 1 at the visited cell, the tabular algorithm. The fast path keeps
the non-zero traces in a list (:class:`Traces`); the reference path keeps a dense array. Both
apply the same cutoff, so they agree exactly.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable


class Params(NamedTuple):
    """The update's parameters (``learner.alpha``, ``gamma``, ``lam``, ``trace_cutoff``, ...)."""

    alpha: float
    gamma: float
    lam: float
    cutoff: float
    bootstrap_terminal: bool
    reset_traces: bool


def params(cfg) -> Params:
    return Params(float(cfg.alpha), float(cfg.gamma), float(cfg.lam), float(cfg.trace_cutoff),
                  bool(cfg.bootstrap_terminal), bool(cfg.reset_traces))


@register_jitable
def bootstraps(terminated, bootstrap_terminal):
    """Whether the update after the last step of an episode bootstraps on Q(s', a')."""
    return not (terminated and not bootstrap_terminal)


@register_jitable
def q_values(W, i, idx, val, k, n, q):
    for a in range(n):
        s = 0.0
        for j in range(k):
            s += val[j] * W[i, idx[j], a]
        q[a] = s


@register_jitable
def q_value(W, i, idx, val, k, a):
    s = 0.0
    for j in range(k):
        s += val[j] * W[i, idx[j], a]
    return s


# -- sparse traces (fast path) ---------------------------------------------------------------

class Traces(NamedTuple):
    """Sparse traces of each agent i: entries m < count[i] are (feature[i, m], action[i, m]) with
    trace value[i, m]; position[i, f, a] is the entry of (f, a), or -1."""

    feature: np.ndarray
    action: np.ndarray
    value: np.ndarray
    count: np.ndarray
    position: np.ndarray


def sparse_traces(agents: int, n_features: int, n_actions: int, capacity: int | None = None,
                  position_dtype=np.int64) -> Traces:
    """Trace storage for ``agents`` agents, ``capacity`` entries each (all pairs by default)."""
    cap = n_features * n_actions if capacity is None else capacity
    return Traces(np.zeros((agents, cap), dtype=np.int64), np.zeros((agents, cap), dtype=np.int64),
                  np.zeros((agents, cap)), np.zeros(agents, dtype=np.int64),
                  np.full((agents, n_features, n_actions), -1, dtype=position_dtype))


def reset_traces(t: Traces) -> None:
    """No trace alive (a new run)."""
    t.count[:] = 0
    t.position[:] = -1


@register_jitable
def mark(i, idx, val, k, a, t):
    """Replacing traces: e(f, a) = phi_f for the active features f of s."""
    tf, ta, te, tn, pos = t.feature, t.action, t.value, t.count, t.position
    for j in range(k):
        f = idx[j]
        m = pos[i, f, a]
        if m >= 0:
            te[i, m] = val[j]
        else:
            m = tn[i]
            tf[i, m] = f
            ta[i, m] = a
            te[i, m] = val[j]
            pos[i, f, a] = m
            tn[i] = m + 1


@register_jitable
def apply(i, W, ad, gl, cutoff, t):
    """W += ad * e; e *= gl; traces below ``cutoff`` are dropped (swap-remove)."""
    tf, ta, te, tn, pos = t.feature, t.action, t.value, t.count, t.position
    m = 0
    while m < tn[i]:
        f = tf[i, m]
        a = ta[i, m]
        W[i, f, a] += ad * te[i, m]
        e = te[i, m] * gl
        if e < cutoff:
            last = tn[i] - 1
            pos[i, f, a] = -1
            if m != last:
                tf[i, m] = tf[i, last]
                ta[i, m] = ta[i, last]
                te[i, m] = te[i, last]
                pos[i, tf[i, m], ta[i, m]] = m
            tn[i] = last  # the entry swapped into m is processed next
        else:
            te[i, m] = e
            m += 1


@register_jitable
def clear(i, t):
    tf, ta, tn, pos = t.feature, t.action, t.count, t.position
    for m in range(tn[i]):
        pos[i, tf[i, m], ta[i, m]] = -1
    tn[i] = 0


# -- dense traces (reference path) -----------------------------------------------------------

def dense_update(W, E, i, idx, val, k, a, ad, gl, cutoff):
    E[i, idx[:k], a] = val[:k]
    W[i] += ad * E[i]
    E[i] *= gl
    E[i][E[i] < cutoff] = 0.0
