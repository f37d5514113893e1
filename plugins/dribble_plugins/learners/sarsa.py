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

Two executions of the update (``learner.trace_update``):

- ``eager``: every live trace adds its share to W at every step, as written above.
- ``lazy``: the same sums, deferred. Between two marks a trace decays geometrically, so its
  share of every step's update is one running sum per agent: A_t = sum_u (alpha delta_u) p_u with
  p_u = (gamma lambda)^(u - T0). A trace marked with value v at step tau has added, by step t,
  v (A_t - A_(tau-1)) / p_tau. That is held back until the entry's Q value is read (a choice, a
  TD error), it is marked again, or the sum is rebased (p below :data:`REBASE`, when every live
  entry is written into W and dropped if it fell below the cutoff). A step costs the same
  whatever the number of live traces. In exact arithmetic the two are the same algorithm; in
  floating point their roundings differ, so their tables agree to rounding, not bit for bit.
  Both paths run the same lazy functions, so they agree exactly with each other.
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
    lazy: bool


TRACE_UPDATES = ("eager", "lazy")


def params(cfg) -> Params:
    return Params(float(cfg.alpha), float(cfg.gamma), float(cfg.lam), float(cfg.trace_cutoff),
                  bool(cfg.bootstrap_terminal), bool(cfg.reset_traces),
                  getattr(cfg, "trace_update", "eager") == "lazy")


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
    trace value[i, m]; position[i, f, a] is the entry of (f, a), or -1.

    The lazy update also keeps, per entry, the running sum at its mark (``base``) and 1 / p at its
    mark (``scale``), with ``value`` the trace at its mark; per agent, the running sum ``acc`` and
    p (``decay``). The eager update leaves those empty."""

    feature: np.ndarray
    action: np.ndarray
    value: np.ndarray
    count: np.ndarray
    position: np.ndarray
    base: np.ndarray
    scale: np.ndarray
    acc: np.ndarray
    decay: np.ndarray


def sparse_traces(agents: int, n_features: int, n_actions: int, capacity: int | None = None,
                  position_dtype=np.int64, lazy: bool = False) -> Traces:
    """Trace storage for ``agents`` agents, ``capacity`` entries each (all pairs by default)."""
    cap = n_features * n_actions if capacity is None else capacity
    lazy_cap = cap if lazy else 0
    return Traces(np.zeros((agents, cap), dtype=np.int64), np.zeros((agents, cap), dtype=np.int64),
                  np.zeros((agents, cap)), np.zeros(agents, dtype=np.int64),
                  np.full((agents, n_features, n_actions), -1, dtype=position_dtype),
                  np.zeros((agents, lazy_cap)), np.zeros((agents, lazy_cap)), np.zeros(agents), np.ones(agents))


def reset_traces(t: Traces) -> None:
    """No trace alive (a new run)."""
    t.count[:] = 0
    t.position[:] = -1
    t.acc[:] = 0.0
    t.decay[:] = 1.0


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


# -- lazy traces (both paths, ``trace_update: lazy``) -------------------------------------------

REBASE = 2.0 ** -20  # rebase the running sum when p falls below this: A - base then loses < 1e-9 relative


@register_jitable
def lazy_pending(t, i, m):
    """What entry m of agent i has added since its mark and W does not hold yet."""
    return t.value[i, m] * t.scale[i, m] * (t.acc[i] - t.base[i, m])


@register_jitable
def lazy_q(W, t, i, f, a):
    """W[i, f, a] with its pending share."""
    m = t.position[i, f, a]
    if m < 0:
        return W[i, f, a]
    return W[i, f, a] + lazy_pending(t, i, m)


@register_jitable
def lazy_q_values(W, t, i, idx, val, k, n, q):
    for a in range(n):
        s = 0.0
        for j in range(k):
            s += val[j] * lazy_q(W, t, i, idx[j], a)
        q[a] = s


@register_jitable
def lazy_q_value(W, t, i, idx, val, k, a):
    s = 0.0
    for j in range(k):
        s += val[j] * lazy_q(W, t, i, idx[j], a)
    return s


@register_jitable
def lazy_mark(i, W, idx, val, k, a, t):
    """Replacing traces: e(f, a) = phi_f from this step on; a live entry's pending share goes into W first."""
    for j in range(k):
        f = idx[j]
        m = t.position[i, f, a]
        if m >= 0:
            W[i, f, a] += lazy_pending(t, i, m)
        else:
            m = t.count[i]
            t.feature[i, m] = f
            t.action[i, m] = a
            t.position[i, f, a] = m
            t.count[i] = m + 1
        t.value[i, m] = val[j]
        t.base[i, m] = t.acc[i]
        t.scale[i, m] = 1.0 / t.decay[i]


@register_jitable
def lazy_apply(i, W, ad, gl, cutoff, t):
    """This step's update ad * e of every live trace, into the running sum; then the decay."""
    t.acc[i] += ad * t.decay[i]
    t.decay[i] *= gl
    if t.decay[i] < REBASE:
        lazy_rebase(i, W, cutoff, t)


@register_jitable
def lazy_rebase(i, W, cutoff, t):
    """Write every pending share into W and restart the running sum; entries whose trace fell
    below ``cutoff`` are dropped (swap-remove)."""
    m = 0
    while m < t.count[i]:
        f = t.feature[i, m]
        a = t.action[i, m]
        W[i, f, a] += lazy_pending(t, i, m)
        e = t.value[i, m] * t.scale[i, m] * t.decay[i]  # the trace at the next step
        if e < cutoff:
            last = t.count[i] - 1
            t.position[i, f, a] = -1
            if m != last:
                t.feature[i, m] = t.feature[i, last]
                t.action[i, m] = t.action[i, last]
                t.value[i, m] = t.value[i, last]
                t.base[i, m] = t.base[i, last]
                t.scale[i, m] = t.scale[i, last]
                t.position[i, t.feature[i, m], t.action[i, m]] = m
            t.count[i] = last  # the entry swapped into m is processed next
        else:
            t.value[i, m] = e
            m += 1
    for m in range(t.count[i]):
        t.base[i, m] = 0.0
        t.scale[i, m] = 1.0
    t.acc[i] = 0.0
    t.decay[i] = 1.0


@register_jitable
def lazy_clear(i, W, t):
    """No trace alive for agent i, its pending shares written into W first."""
    for m in range(t.count[i]):
        W[i, t.feature[i, m], t.action[i, m]] += lazy_pending(t, i, m)
    clear(i, t)
    t.acc[i] = 0.0
    t.decay[i] = 1.0


def lazy_table(W: np.ndarray, t: Traces) -> np.ndarray:
    """A copy of W with every pending share added: the Q values the agents read (their policy)."""
    out = np.array(W, dtype=np.float64)
    for i in range(len(t.count)):
        for m in range(int(t.count[i])):
            out[i, t.feature[i, m], t.action[i, m]] += lazy_pending(t, i, m)
    return out


# -- dense traces (reference path) -----------------------------------------------------------

def dense_update(W, E, i, idx, val, k, a, ad, gl, cutoff):
    E[i, idx[:k], a] = val[:k]
    W[i] += ad * E[i]
    E[i] *= gl
    E[i][E[i] < cutoff] = 0.0
