"""The decentralized learner's kernel: its three agents as the episode protocol's agents.

``choose`` and ``update`` are the agents' side of one step, on the arrays of the record
:class:`.spec.Agents`; ``begin``, ``step`` and ``end`` are the protocol's hooks (``dribble.protocol``),
registered for that record, so ``run_chunk`` is the protocol compiled with the kinematic model as its world.

The agents' side is compiled without numba's reference counting (``_nrt=False``). With it, a
function that takes arrays and calls anything that can fail counts a reference to each of them
on entry and drops it on return (numba prunes such pairs only in functions that call nothing),
and a record of some twenty arrays passed down three calls deep made that most of a step's
time. These functions allocate nothing (numba refuses to compile an allocation there) and only
borrow arrays their caller holds for the whole call. ``run_chunk`` itself is compiled so too, on
buffers its caller allocates (``protocol.run_episodes_in``).

The hooks are inlined into the episode loop, and the step's ``choose`` and ``update`` into the step
(numba's IR inlining, ``inline="always"``). A call boundary there passed the record's arrays,
some two hundred machine words, on every call, and kept them alive across the whole loop: inlined,
a step costs about a quarter less (1.3-1.4x the steps per second, ``python -m dribble.bench``), with
the same operations in the same order, so the same numbers. ``begin`` and ``end``, once an episode,
call their out-of-line copies, which keeps the kernel's compilation about 12 s shorter than
inlining those too.

The reference path (``learner.DecentralizedLearner``'s Python methods) makes the same choices
with the same ``register_jitable`` feature, selection and source functions and the same random
draws in the same order; its traces are dense, these sparse, with the same cutoff. The tables of
both paths are bit-identical (``tests/test_fast_path.py``). Compilation is cached on disk.
"""
from __future__ import annotations

import types

import numpy as np
from numba import njit
from numba.extending import overload, register_jitable

from dribble import protocol

from ... import sources
from ...kernel_cache import cached
from ...kernel_check import entry_point
from ...selection import round_index
from .. import features as feat
from .. import sarsa
from .spec import ALIGN, RL, SOURCE, Agents

@register_jitable(_nrt=False)
def choose(fspec, W, sp, traces, grids, nact, lo, hi, step, drivers, rho_only, use_source, tspec, sspec, obs, eps,
           beta, first, rng, acts, speeds, fidx, fval, fk, q, work):
    """The three agents' actions at ``obs`` into one slot's ``acts``, ``speeds``, ``fidx``, ``fval``, ``fk``
    (the arrays of :class:`.spec.Agents` it needs)."""
    # the record's working rows (no allocation here): source speeds, alignment speeds, lookup point
    src, align, o = work[0], work[1], work[2]
    for j in range(3):
        src[j] = 0.0
        align[j] = 0.0
    if use_source:
        protocol.source_speeds(sspec, obs, src)
    align_needed = False
    for i in range(3):
        if drivers[i] == ALIGN:
            align_needed = True
    if align_needed:
        sources.alignment_speeds(obs, align)
    for i in range(3):
        n = nact[i]
        if drivers[i] == ALIGN:
            acts[i] = -1
            speeds[i] = min(max(align[i], lo[i]), hi[i])
            continue
        s_i = -1
        if use_source:
            v = min(max(src[i], lo[i]), hi[i])
            s_i = round_index((v - lo[i]) / step[i], n)
        if drivers[i] == SOURCE:
            acts[i] = s_i
            speeds[i] = grids[i, s_i]
            continue
        o[0] = obs[0]
        o[1] = 0.0 if rho_only[i] else obs[1]
        o[2] = 0.0 if rho_only[i] else obs[2]
        fk[i] = feat.features(fspec, o, fidx[i], fval[i])
        if sp.lazy:
            sarsa.lazy_q_values(W, traces, i, fidx[i], fval[i], fk[i], n, q[i])
        else:
            sarsa.q_values(W, i, fidx[i], fval[i], fk[i], n, q[i])
        a = protocol.transfer_select(tspec, q[i], n, s_i, eps, beta, first, rng)
        acts[i] = a
        speeds[i] = grids[i, a]


@register_jitable(_nrt=False)
def update(W, drivers, p, traces, r, bootstrap, acts, fidx, fval, fk, acts2, q):
    """SARSA(lambda) update of every RL agent for (s, a) -> r, (s', a'): ``acts``, ``fidx``, ``fval``,
    ``fk`` of the current slot, ``acts2`` of the next; 0, or 1 + the first agent whose TD error is
    not finite."""
    for i in range(3):
        if drivers[i] != RL:
            continue
        if bootstrap:
            target = r[i] + p.gamma * q[i, acts2[i]]
        else:
            target = r[i]
        idx, val, k, a = fidx[i], fval[i], fk[i], acts[i]
        if p.lazy:
            delta = target - sarsa.lazy_q_value(W, traces, i, idx, val, k, a)
        else:
            delta = target - sarsa.q_value(W, i, idx, val, k, a)
        if not np.isfinite(delta):
            return i + 1
        if p.lazy:
            sarsa.lazy_mark(i, W, idx, val, k, a, traces)
            sarsa.lazy_apply(i, W, p.alpha * delta, p.gamma * p.lam, p.cutoff, traces)
        else:
            sarsa.mark(i, idx, val, k, a, traces)
            sarsa.apply(i, W, p.alpha * delta, p.gamma * p.lam, p.cutoff, traces)
    return 0


def _inlined_twin(fn):
    """``fn`` again under another name, compiled into the function that calls it (numba's IR inlining):
    one source, called out of line where it is rare and inlined where it is hot."""
    twin = types.FunctionType(fn.__code__, fn.__globals__, f"{fn.__name__}_inlined", fn.__defaults__, fn.__closure__)
    return register_jitable(_nrt=False, inline="always")(twin)


choose_inlined = _inlined_twin(choose)
update_inlined = _inlined_twin(update)


# -- the protocol's hooks ----------------------------------------------------------------------
# The hooks are the overloads' implementations themselves (no wrapper to pass the record through);
# each unpacks the record once, into ``choose`` and ``update`` (``step``: their inlined twins).

@register_jitable(_nrt=False)
def begin(A, obs, eps, beta, learn, rng, speeds):
    if learn and A.sarsa.reset_traces:
        for i in range(3):
            if A.sarsa.lazy:
                sarsa.lazy_clear(i, A.W, A.traces)
            else:
                sarsa.clear(i, A.traces)
    s = A.slot[0]
    choose(A.features, A.W, A.sarsa, A.traces, A.grids, A.n_actions, A.lo, A.hi, A.step, A.drivers, A.rho_only, A.use_source,
           A.transfer, A.source, obs, eps, beta, True, rng, A.acts[s], A.speeds[s], A.fidx[s], A.fval[s],
           A.fk[s], A.q, A.work)
    for i in range(3):
        speeds[i] = A.speeds[s, i]


@register_jitable(_nrt=False)
def step(A, obs, r, eps, beta, learn, rng, speeds):
    cur = A.slot[0]
    nxt = 1 - cur
    choose_inlined(A.features, A.W, A.sarsa, A.traces, A.grids, A.n_actions, A.lo, A.hi, A.step, A.drivers, A.rho_only,
                   A.use_source, A.transfer, A.source, obs, eps, beta, False, rng, A.acts[nxt], A.speeds[nxt],
                   A.fidx[nxt], A.fval[nxt], A.fk[nxt], A.q, A.work)
    if learn:
        bad = update_inlined(A.W, A.drivers, A.sarsa, A.traces, r, True, A.acts[cur], A.fidx[cur], A.fval[cur],
                             A.fk[cur], A.acts[nxt], A.q)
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
        choose(A.features, A.W, A.sarsa, A.traces, A.grids, A.n_actions, A.lo, A.hi, A.step, A.drivers, A.rho_only, A.use_source,
               A.transfer, A.source, obs, eps, beta, False, rng, A.acts[nxt], A.speeds[nxt], A.fidx[nxt],
               A.fval[nxt], A.fk[nxt], A.q, A.work)
    return update(A.W, A.drivers, A.sarsa, A.traces, r, bootstrap, A.acts[cur], A.fidx[cur], A.fval[cur],
                  A.fk[cur], A.acts[nxt], A.q)


@overload(protocol.agents_begin, jit_options={'_nrt': False}, inline='always')
def _begin(A, obs, eps, beta, learn, rng, speeds):
    if protocol.is_record(A, Agents):
        return begin


@overload(protocol.agents_step, jit_options={'_nrt': False}, inline='always')
def _step(A, obs, r, eps, beta, learn, rng, speeds):
    if protocol.is_record(A, Agents):
        return step


@overload(protocol.agents_end, jit_options={'_nrt': False}, inline='always')
def _end(A, obs, r, terminated, eps, beta, learn, rng):
    if protocol.is_record(A, Agents):
        return end


# -- compiled entry points -----------------------------------------------------------------------

@cached
@njit(cache=True, _nrt=False)
def run_chunk(world, world_rng, agents, agent_rng, eps, beta, learn_, out, obs, r, speeds):
    """Whole episodes on a compiled world (``dribble.protocol.run_episodes``)."""
    return protocol.run_episodes_in(world, world_rng, agents, agent_rng, eps, beta, learn_, out, obs, r, speeds)


@cached
@njit(cache=True)
def begin_jit(A, obs, eps, beta, learn_, rng, speeds):
    begin(A, obs, eps, beta, learn_, rng, speeds)


@cached
@njit(cache=True)
def step_jit(A, obs, r, eps, beta, learn_, rng, speeds):
    return step(A, obs, r, eps, beta, learn_, rng, speeds)


@cached
@njit(cache=True)
def end_jit(A, obs, r, terminated, eps, beta, learn_, rng):
    return end(A, obs, r, terminated, eps, beta, learn_, rng)


class StepAgents:
    """The compiled agents as the protocol's agents for a world written in Python: one compiled
    call per hook (the step-by-step path of a Python simulator).

    Each hook's entry point is looked up once, at its first call: the dispatcher would otherwise
    type the record (some twenty arrays) on every call, which costs more than the hook itself."""

    def __init__(self, agents: Agents):
        self.a = agents
        self._begin = self._step = self._end = None

    def begin(self, obs, eps, beta, learn_, rng, speeds):
        args = (self.a, obs, eps, beta, learn_, rng, speeds)
        if self._begin is None:
            self._begin = entry_point(begin_jit, args)
        self._begin(*args)

    def step(self, obs, r, eps, beta, learn_, rng, speeds):
        args = (self.a, obs, r, eps, beta, learn_, rng, speeds)
        if self._step is None:
            self._step = entry_point(step_jit, args)
        return self._step(*args)

    def end(self, obs, r, terminated, eps, beta, learn_, rng):
        args = (self.a, obs, r, terminated, eps, beta, learn_, rng)
        if self._end is None:
            self._end = entry_point(end_jit, args)
        return self._end(*args)


def compile_hooks(agents: Agents, plugins) -> None:
    """Compile (or load) the three hooks of :class:`StepAgents` for this record now (``...kernel_check``)."""
    obs, r, speeds, rng = np.zeros(3), np.zeros(3), np.zeros(3), np.random.default_rng(0)
    entry_point(begin_jit, (agents, obs, 0.0, 0.0, True, rng, speeds), plugins)
    entry_point(step_jit, (agents, obs, r, 0.0, 0.0, True, rng, speeds), plugins)
    entry_point(end_jit, (agents, obs, r, True, 0.0, 0.0, True, rng), plugins)
