"""The episode protocol: the one definition of an episode, for every path.

An episode is: reset the world; the agents choose; then, step after step, the world advances
under the chosen speeds and rewards the agents, the step is recorded in the episode's
statistics, and either the episode ends (the agents take their last update, ``agents_end``) or
the agents learn and choose again (``agents_step``). :func:`run_episodes` writes this loop once.

It is ``register_jitable``, so it has two executions:

- compiled, inside a learner's whole-episode kernel (``dribble_plugins.learners.*.kernel``):
  ``world`` and ``agents`` are named records (``typing.NamedTuple``) and the six hooks below
  resolve at compile time to the record's kernel functions (``numba.extending.overload``);
- plain Python (the reference path, the step-by-step path of a Python simulator, replays):
  the hooks call the methods of :class:`SimulatorWorld` and :class:`LearnerAgents`, which drive
  any plugin through its interface (``dribble.interfaces``), or of a learner's compiled agents.

The per-episode statistics are one named column set, :data:`STATS`.

The hook contract (each a method of the Python objects, an overload for the records):

- ``world_reset(world, rng, obs)``: a new episode; the first observation into ``obs``.
- ``world_step(world, rng, speeds, steps, obs, r)`` -> ``(code, fault, terminated, truncated)``:
  one decision period under ``speeds`` (``steps`` decisions so far, this one included); the
  observation and the three rewards into ``obs`` and ``r``; ``code`` indexes ``TERMINATIONS``.
- ``agents_begin(agents, obs, eps, beta, learn, rng, speeds)``: the first choice into ``speeds``.
- ``agents_step(agents, obs, r, eps, beta, learn, rng, speeds)`` -> ``bad``: learn from the step
  (when ``learn``) and choose again into ``speeds``.
- ``agents_end(agents, obs, r, terminated, eps, beta, learn, rng)`` -> ``bad``: the last update.

``bad`` is 0, or 1 + the index of the agent whose update went non-finite: the episode stops there.

The agents in turn reach a transfer and a source through two more stubs, resolved the same way on
the type of the plugin's ``kernel_spec()`` record, so a plugin package can compile its own:

- ``transfer_select(transfer, q, n, src, eps, beta, first, rng)`` -> the action index among the first
  ``n`` of ``q`` (``Transfer.select``'s arguments, with ``n`` as the row may be longer);
- ``source_speeds(source, obs, out)``: the source's speeds at ``obs`` into ``out`` (``Source.speeds``).

An overload claims its record with :func:`is_record`.
"""
from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import register_jitable

from .interfaces import TERMINATIONS

# the per-episode statistics: one row per episode, these columns
STATS = ("steps", "faults", "reward_x", "reward_y", "reward_theta", "termination", "bad_agent")
STEPS, FAULTS, R_X, R_Y, R_TH, TERM, BAD_AGENT = range(len(STATS))
N_STATS = len(STATS)


# -- the hooks' plain-Python execution: the objects' own methods -----------------------------

def world_reset(world, rng, obs):
    world.reset(rng, obs)


def world_step(world, rng, speeds, steps, obs, r):
    return world.step(rng, speeds, steps, obs, r)


def agents_begin(agents, obs, eps, beta, learn, rng, speeds):
    agents.begin(obs, eps, beta, learn, rng, speeds)


def agents_step(agents, obs, r, eps, beta, learn, rng, speeds):
    return agents.step(obs, r, eps, beta, learn, rng, speeds)


def agents_end(agents, obs, r, terminated, eps, beta, learn, rng):
    return agents.end(obs, r, terminated, eps, beta, learn, rng)


def transfer_select(transfer, q, n, src, eps, beta, first, rng):
    return transfer.select(q[:n], src, eps, beta, first, rng)


def source_speeds(source, obs, out):
    out[:] = source.speeds(obs)


def is_record(numba_type, record_class) -> bool:
    """Whether ``numba_type`` is numba's type of a ``record_class`` value: the test of an overload."""
    return isinstance(numba_type, types.BaseNamedTuple) and numba_type.instance_class is record_class


# -- the episode -------------------------------------------------------------------------------

@register_jitable
def record_step(out, e, r, fault):
    """One step into episode ``e``'s statistics: the three rewards, and a fault step."""
    out[e, R_X] += r[0]
    out[e, R_Y] += r[1]
    out[e, R_TH] += r[2]
    if fault:
        out[e, FAULTS] += 1.0


@register_jitable
def buffers():
    """Fresh observation, reward and speed buffers for :func:`run_episodes_in`."""
    return np.zeros(3), np.zeros(3), np.zeros(3)


@register_jitable
def run_episodes(world, world_rng, agents, agent_rng, eps, beta, learn, out):
    """Run ``len(eps)`` episodes; their statistics (:data:`STATS`) into ``out`` (n, N_STATS).

    Returns the number of episodes completed: fewer when an agent's update went non-finite, that
    episode's row then ending at the step where it did, with ``bad_agent`` set.
    """
    obs, r, speeds = buffers()
    return run_episodes_in(world, world_rng, agents, agent_rng, eps, beta, learn, out, obs, r, speeds)


@register_jitable(_nrt=False)
def run_episodes_in(world, world_rng, agents, agent_rng, eps, beta, learn, out, obs, r, speeds):
    """:func:`run_episodes` on the caller's observation, reward and speed buffers (no allocation)."""
    for e in range(len(eps)):
        for c in range(N_STATS):
            out[e, c] = 0.0
        world_reset(world, world_rng, obs)
        agents_begin(agents, obs, eps[e], beta[e], learn, agent_rng, speeds)
        steps = 0
        while True:
            steps += 1
            code, fault, terminated, truncated = world_step(world, world_rng, speeds, steps, obs, r)
            record_step(out, e, r, fault)
            if terminated or truncated:
                bad = agents_end(agents, obs, r, terminated, eps[e], beta[e], learn, agent_rng)
            else:
                bad = agents_step(agents, obs, r, eps[e], beta[e], learn, agent_rng, speeds)
            if bad != 0 or terminated or truncated:
                out[e, STEPS] = steps
                out[e, TERM] = code
                out[e, BAD_AGENT] = bad
                if bad != 0:
                    return e
                break
    return len(eps)


# -- any plugin, through its Python interface --------------------------------------------------

class SimulatorWorld:
    """A :class:`~dribble.interfaces.Simulator` as the protocol's world (it draws from its own
    ``np_random``). ``on_step(simulator, speeds, obs, rewards, info)``, when given, sees every
    step, and each reset with ``speeds`` and ``rewards`` None (a recorder, e.g. ``dribble.replay``)."""

    def __init__(self, simulator, on_step=None):
        self.simulator, self.on_step = simulator, on_step

    def reset(self, rng, obs):
        o, info = self.simulator.reset()
        obs[:] = o
        if self.on_step is not None:
            self.on_step(self.simulator, None, o, None, info)

    def step(self, rng, speeds, steps, obs, r):
        o, rewards, terminated, truncated, info = self.simulator.step(speeds.copy())
        obs[:] = o
        r[:] = rewards
        if self.on_step is not None:
            self.on_step(self.simulator, speeds, o, rewards, info)
        return TERMINATIONS.index(info["termination"]), bool(info["fault"]), bool(terminated), bool(truncated)


class LearnerAgents:
    """A :class:`~dribble.interfaces.Learner` as the protocol's agents (it holds its own agent stream).

    The learner gets its own copies of the observation and rewards; a non-finite value is found
    by the runner's check after the episode (``dribble.runner.check_finite``), so ``bad`` is 0."""

    def __init__(self, learner):
        self.learner = learner

    def begin(self, obs, eps, beta, learn, rng, speeds):
        speeds[:] = self.learner.begin_episode(obs.copy(), float(eps), float(beta), bool(learn))

    def step(self, obs, r, eps, beta, learn, rng, speeds):
        speeds[:] = self.learner.step(obs.copy(), r.copy())
        return 0

    def end(self, obs, r, terminated, eps, beta, learn, rng):
        self.learner.end_episode(obs.copy(), r.copy(), bool(terminated))
        return 0
