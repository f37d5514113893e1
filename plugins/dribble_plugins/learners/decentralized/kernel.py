"""The decentralized learner's kernel: its three agents as the episode protocol's agents.

``choose`` and ``learn`` are the agents' side of one step, on the record :class:`.spec.Agents`;
``begin``, ``step`` and ``end`` are the protocol's hooks (``dribble.protocol``), registered for
that record, so ``run_chunk`` is the protocol compiled with the kinematic model as its world.
The reference path (``learner.DecentralizedLearner``'s Python methods) makes the same choices
with the same ``register_jitable`` feature, selection and source functions and the same random
draws in the same order; its traces are dense, these sparse, with the same cutoff. The tables of
both paths are bit-identical (``tests/test_fast_path.py``). Compilation is cached on disk.
"""
from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import overload, register_jitable

from dribble import protocol

from ... import sources
from ...kernel_cache import drop_stale_cache
from ...selection import round_index, select
from .. import features as feat
from .. import sarsa
from .spec import ALIGN, RL, SOURCE, Agents

drop_stale_cache(__file__)


@register_jitable
def choose(A, obs, eps, beta, first, rng, s):
    """The three agents' actions at ``obs`` into slot ``s``."""
    acts, speeds, fidx, fval, fk = A.acts[s], A.speeds[s], A.fidx[s], A.fval[s], A.fk[s]
    lo, hi, step = A.lo, A.hi, A.step
    src = np.zeros(3)
    if A.use_source:
        sources.linear_speeds(A.source, obs, src)
    align = np.zeros(3)
    align_needed = False
    for i in range(3):
        if A.drivers[i] == ALIGN:
            align_needed = True
    if align_needed:
        sources.alignment_speeds(obs, align)
    o = np.zeros(3)
    for i in range(3):
        n = A.n_actions[i]
        if A.drivers[i] == ALIGN:
            acts[i] = -1
            speeds[i] = min(max(align[i], lo[i]), hi[i])
            continue
        s_i = -1
        if A.use_source:
            v = min(max(src[i], lo[i]), hi[i])
            s_i = round_index((v - lo[i]) / step[i], n)
        if A.drivers[i] == SOURCE:
            acts[i] = s_i
            speeds[i] = A.grids[i, s_i]
            continue
        o[0] = obs[0]
        o[1] = 0.0 if A.rho_only[i] else obs[1]
        o[2] = 0.0 if A.rho_only[i] else obs[2]
        fk[i] = feat.features(A.features, o, fidx[i], fval[i])
        sarsa.q_values(A.W, i, fidx[i], fval[i], fk[i], n, A.q[i])
        a = select(A.transfer, A.q[i], n, s_i, eps, beta, first, rng)
        acts[i] = a
        speeds[i] = A.grids[i, a]


@register_jitable
def learn(A, r, bootstrap, cur, nxt):
    """SARSA(lambda) update of every RL agent for (s, a) -> r, (s', a') (slots ``cur``, ``nxt``);
    0, or 1 + the first agent whose TD error is not finite."""
    p = A.sarsa
    for i in range(3):
        if A.drivers[i] != RL:
            continue
        if bootstrap:
            target = r[i] + p.gamma * A.q[i, A.acts[nxt, i]]
        else:
            target = r[i]
        idx, val, k, a = A.fidx[cur, i], A.fval[cur, i], A.fk[cur, i], A.acts[cur, i]
        delta = target - sarsa.q_value(A.W, i, idx, val, k, a)
        if not np.isfinite(delta):
            return i + 1
        sarsa.mark(i, idx, val, k, a, A.traces)
        sarsa.apply(i, A.W, p.alpha * delta, p.gamma * p.lam, p.cutoff, A.traces)
    return 0


# -- the protocol's hooks ----------------------------------------------------------------------

@register_jitable
def begin(A, obs, eps, beta, learn_, rng, speeds):
    if learn_ and A.sarsa.reset_traces:
        for i in range(3):
            sarsa.clear(i, A.traces)
    s = A.slot[0]
    choose(A, obs, eps, beta, True, rng, s)
    for i in range(3):
        speeds[i] = A.speeds[s, i]


@register_jitable
def step(A, obs, r, eps, beta, learn_, rng, speeds):
    cur = A.slot[0]
    nxt = 1 - cur
    choose(A, obs, eps, beta, False, rng, nxt)
    if learn_:
        bad = learn(A, r, True, cur, nxt)
        if bad != 0:
            return bad
    A.slot[0] = nxt
    for i in range(3):
        speeds[i] = A.speeds[nxt, i]
    return 0


@register_jitable
def end(A, obs, r, terminated, eps, beta, learn_, rng):
    if not learn_:
        return 0
    cur = A.slot[0]
    nxt = 1 - cur
    bootstrap = sarsa.bootstraps(terminated, A.sarsa.bootstrap_terminal)
    if bootstrap:
        choose(A, obs, eps, beta, False, rng, nxt)
    return learn(A, r, bootstrap, cur, nxt)


def _is_agents(a) -> bool:
    return isinstance(a, types.BaseNamedTuple) and a.instance_class is Agents


@overload(protocol.agents_begin)
def _begin(agents, obs, eps, beta, learn_, rng, speeds):
    if _is_agents(agents):
        return lambda agents, obs, eps, beta, learn_, rng, speeds: begin(agents, obs, eps, beta, learn_, rng, speeds)


@overload(protocol.agents_step)
def _step(agents, obs, r, eps, beta, learn_, rng, speeds):
    if _is_agents(agents):
        return lambda agents, obs, r, eps, beta, learn_, rng, speeds: step(agents, obs, r, eps, beta, learn_, rng,
                                                                           speeds)


@overload(protocol.agents_end)
def _end(agents, obs, r, terminated, eps, beta, learn_, rng):
    if _is_agents(agents):
        return lambda agents, obs, r, terminated, eps, beta, learn_, rng: end(agents, obs, r, terminated, eps, beta,
                                                                              learn_, rng)


# -- compiled entry points -----------------------------------------------------------------------

@njit(cache=True)
def run_chunk(world, world_rng, agents, agent_rng, eps, beta, learn_, out):
    """Whole episodes on a compiled world (``dribble.protocol.run_episodes``)."""
    return protocol.run_episodes(world, world_rng, agents, agent_rng, eps, beta, learn_, out)


@njit(cache=True)
def begin_jit(A, obs, eps, beta, learn_, rng, speeds):
    begin(A, obs, eps, beta, learn_, rng, speeds)


@njit(cache=True)
def step_jit(A, obs, r, eps, beta, learn_, rng, speeds):
    return step(A, obs, r, eps, beta, learn_, rng, speeds)


@njit(cache=True)
def end_jit(A, obs, r, terminated, eps, beta, learn_, rng):
    return end(A, obs, r, terminated, eps, beta, learn_, rng)


class StepAgents:
    """The compiled agents as the protocol's agents for a world written in Python: one compiled
    call per hook (the step-by-step path of a Python simulator)."""

    def __init__(self, agents: Agents):
        self.a = agents

    def begin(self, obs, eps, beta, learn_, rng, speeds):
        begin_jit(self.a, obs, eps, beta, learn_, rng, speeds)

    def step(self, obs, r, eps, beta, learn_, rng, speeds):
        return step_jit(self.a, obs, r, eps, beta, learn_, rng, speeds)

    def end(self, obs, r, terminated, eps, beta, learn_, rng):
        return end_jit(self.a, obs, r, terminated, eps, beta, learn_, rng)
