"""The centralized learner's kernel: one agent over the joint action as the episode protocol's agents.

``choose`` and ``update`` are the agent's side of one step on the record :class:`.spec.Agents`;
``begin``, ``step`` and ``end`` are the protocol's hooks (``dribble.protocol``) for that record,
so ``run_chunk`` is the protocol compiled with the kinematic model as its world. Like the
decentralized kernel's, they are compiled without reference counting (``_nrt=False``: they
allocate nothing and only borrow their caller's arrays), and the hooks are the overloads'
implementations themselves.

The reference path (``learner.CentralizedLearner``) calls the same ``register_jitable`` feature, trace and
selection functions and draws the same random numbers in the same order; it keeps its traces in
a dict, this kernel in the sparse list of :mod:`..sarsa`, with the same cutoff.
"""
from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import overload, register_jitable

from dribble import protocol

from ... import sources  # noqa: F401  (its overload of protocol.source_speeds, for the built-in sources)
from ...kernel_cache import cached
from ...selection import round_index
from .. import features as feat
from .. import sarsa
from .spec import Agents

@register_jitable(_nrt=False)
def choose(A, obs, eps, beta, first, rng, s):
    """The joint action at ``obs`` into slot ``s`` (as ``CentralizedLearner._choose``)."""
    nact = A.n_actions
    n_joint = A.W.shape[2]
    k = feat.features(A.features, obs, A.fidx[s], A.fval[s])
    sarsa.q_values(A.W, 0, A.fidx[s], A.fval[s], k, n_joint, A.q)
    src = -1
    if A.use_source:
        v3, ind = A.work, A.ind  # the record's working rows (no allocation here)
        protocol.source_speeds(A.source, obs, v3)
        for i in range(3):
            v = min(max(v3[i], A.lo[i]), A.hi[i])
            ind[i] = round_index((v - A.lo[i]) / A.step[i], nact[i])
        src = (ind[0] * nact[1] + ind[1]) * nact[2] + ind[2]
    a = protocol.transfer_select(A.transfer, A.q, n_joint, src, eps, beta, first, rng)
    A.speeds[s, 0] = A.grids[0, a // (nact[1] * nact[2])]
    A.speeds[s, 1] = A.grids[1, (a // nact[2]) % nact[1]]
    A.speeds[s, 2] = A.grids[2, a % nact[2]]
    A.act[s] = a
    A.k[s] = k


@register_jitable(_nrt=False)
def update(A, r, bootstrap, cur, nxt):
    """SARSA(lambda) on the summed reward for (s, a) -> r, (s', a'); 0, or 1 when the TD error is not finite."""
    p = A.sarsa
    reward = r[0] + r[1] + r[2]
    target = reward + p.gamma * A.q[A.act[nxt]] if bootstrap else reward
    delta = target - sarsa.q_value(A.W, 0, A.fidx[cur], A.fval[cur], A.k[cur], A.act[cur])
    if not np.isfinite(delta):
        return 1
    sarsa.mark(0, A.fidx[cur], A.fval[cur], A.k[cur], A.act[cur], A.traces)
    sarsa.apply(0, A.W, p.alpha * delta, p.gamma * p.lam, p.cutoff, A.traces)
    return 0


# -- the protocol's hooks ----------------------------------------------------------------------

@register_jitable(_nrt=False)
def begin(A, obs, eps, beta, learn, rng, speeds):
    if learn and A.sarsa.reset_traces:
        sarsa.clear(0, A.traces)
    s = A.slot[0]
    choose(A, obs, eps, beta, True, rng, s)
    for i in range(3):
        speeds[i] = A.speeds[s, i]


@register_jitable(_nrt=False)
def step(A, obs, r, eps, beta, learn, rng, speeds):
    cur = A.slot[0]
    nxt = 1 - cur
    choose(A, obs, eps, beta, False, rng, nxt)
    if learn:
        bad = update(A, r, True, cur, nxt)
        if bad != 0:
            return bad
    A.slot[0] = nxt
    for i in range(3):
        speeds[i] = A.speeds[nxt, i]
    return 0


@register_jitable(_nrt=False)
def end(A, obs, r, terminated, eps, beta, learn, rng):
    if not learn:
        return 0
    cur = A.slot[0]
    nxt = 1 - cur
    bootstrap = sarsa.bootstraps(terminated, A.sarsa.bootstrap_terminal)
    if bootstrap:
        choose(A, obs, eps, beta, False, rng, nxt)
    return update(A, r, bootstrap, cur, nxt)


@overload(protocol.agents_begin, jit_options={"_nrt": False})
def _begin(A, obs, eps, beta, learn, rng, speeds):
    if protocol.is_record(A, Agents):
        return begin


@overload(protocol.agents_step, jit_options={"_nrt": False})
def _step(A, obs, r, eps, beta, learn, rng, speeds):
    if protocol.is_record(A, Agents):
        return step


@overload(protocol.agents_end, jit_options={"_nrt": False})
def _end(A, obs, r, terminated, eps, beta, learn, rng):
    if protocol.is_record(A, Agents):
        return end


@cached
@njit(cache=True, _nrt=False)
def run_chunk(world, world_rng, agents, agent_rng, eps, beta, learn_, out, obs, r, speeds):
    """Whole episodes on a compiled world (``dribble.protocol.run_episodes_in``, on ``protocol.buffers()``)."""
    return protocol.run_episodes_in(world, world_rng, agents, agent_rng, eps, beta, learn_, out, obs, r, speeds)
