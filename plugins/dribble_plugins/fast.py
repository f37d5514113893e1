"""The compiled fast path: whole episodes of the built-in plugins in one numba call.

``run_episodes`` is the reference path of ``learners.decentralized`` (one Python call per step
and per plugin) fused into one loop: the same ``register_jitable`` model, feature, selection and
source functions, and the same random draws from the same two generators (world, agents) in the
same order. Traces are sparse here and dense there, with the same cutoff. The tables of both
paths are bit-identical (``tests/test_fast_path.py``). Compilation is cached on disk.
"""
from __future__ import annotations


import numpy as np
from numba import njit

from dribble.interfaces import Simulator

from . import sources
from .learners import features as feat
from .learners import sarsa
from .learners.decentralized import ALIGN, RL, SOURCE, DecentralizedLearner
from .selection import round_index, select
from .simulators import model
from .simulators.kinematic import KinematicSimulator
from .sources import LinearSource
from .transfers import _SpecTransfer
from .kernel_cache import drop_stale_cache



drop_stale_cache(__file__)

# columns of the per-episode statistics
STEPS, FAULTS, R_X, R_Y, R_TH, TERM, BAD_AGENT = range(7)
N_STATS = 7


@njit(cache=True)
def _choose(obs, fspec, W, grids, nact, lo, hi, step, drivers, rho_only, use_source, tspec, sspec,
            eps, beta, first, rng, acts, speeds, fidx, fval, fk, qbuf):
    src = np.zeros(3)
    if use_source:
        sources.linear_speeds(sspec, obs, src)
    align = np.zeros(3)
    align_needed = False
    for i in range(3):
        if drivers[i] == ALIGN:
            align_needed = True
    if align_needed:
        sources.alignment_speeds(obs, align)
    o = np.zeros(3)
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
        sarsa.q_values(W, i, fidx[i], fval[i], fk[i], n, qbuf[i])
        a = select(tspec, qbuf[i], n, s_i, eps, beta, first, rng)
        acts[i] = a
        speeds[i] = grids[i, a]


@njit(cache=True)
def _learn(W, r, bootstrap, acts, fidx, fval, fk, acts2, q2, lp, drivers, tf, ta, te, tn, pos):
    """SARSA(lambda) update of every RL agent for (s, a) -> r, (s', a'); 0, or 1 + a non-finite agent."""
    alpha, gamma, lam, cutoff = lp[0], lp[1], lp[2], lp[3]
    for i in range(3):
        if drivers[i] != RL:
            continue
        if bootstrap:
            target = r[i] + gamma * q2[i, acts2[i]]
        else:
            target = r[i]
        delta = target - sarsa.q_value(W, i, fidx[i], fval[i], fk[i], acts[i])
        if not np.isfinite(delta):
            return i + 1
        sarsa.mark(i, fidx[i], fval[i], fk[i], acts[i], tf, ta, te, tn, pos)
        sarsa.apply(i, W, alpha * delta, gamma * lam, cutoff, tf, ta, te, tn, pos)
    return 0


@njit(cache=True)
def run_episodes(p, fspec, W, grids, nact, lo, hi, step, drivers, rho_only, use_source, tspec, sspec,
                 lp, tf, ta, te, tn, pos, eps, beta, learn, world_rng, agent_rng, out):
    """Run ``len(eps)`` episodes; per-episode statistics into ``out`` (n, N_STATS).

    ``lp``: alpha, gamma, lambda, trace cutoff, bootstrap_terminal, reset_traces.
    Returns the number of episodes completed (fewer when a value went non-finite).
    """
    bootstrap_terminal = lp[4] > 0.0
    reset_traces = lp[5] > 0.0
    k_max = fidx_size = feat.max_active(fspec)
    n_max = grids.shape[1]
    w = np.zeros(model.N_WORLD)
    g = np.zeros(5)
    obs = np.zeros(3)
    r = np.zeros(3)
    acts = np.zeros(3, dtype=np.int64)
    acts2 = np.zeros(3, dtype=np.int64)
    speeds = np.zeros(3)
    speeds2 = np.zeros(3)
    fidx = np.zeros((3, fidx_size), dtype=np.int64)
    fval = np.zeros((3, k_max))
    fk = np.zeros(3, dtype=np.int64)
    fidx2 = np.zeros((3, fidx_size), dtype=np.int64)
    fval2 = np.zeros((3, k_max))
    fk2 = np.zeros(3, dtype=np.int64)
    q2 = np.zeros((3, n_max))
    for e in range(len(eps)):
        for c in range(N_STATS):
            out[e, c] = 0.0
        if learn and reset_traces:
            for i in range(3):
                sarsa.clear(i, tf, ta, tn, pos)
        model.reset_world(w, p, world_rng, g, obs)
        _choose(obs, fspec, W, grids, nact, lo, hi, step, drivers, rho_only, use_source, tspec, sspec,
                eps[e], beta[e], True, agent_rng, acts, speeds, fidx, fval, fk, q2)
        steps = 0
        while True:
            steps += 1
            code, fault = model.decision(w, speeds, p, world_rng, g, obs, r, steps)
            out[e, R_X] += r[0]
            out[e, R_Y] += r[1]
            out[e, R_TH] += r[2]
            if fault:
                out[e, FAULTS] += 1.0
            terminated = code != model.RUNNING and code != model.TIME_LIMIT
            done = code != model.RUNNING
            bootstrap = not (terminated and not bootstrap_terminal)
            if learn or not done:
                if bootstrap:
                    _choose(obs, fspec, W, grids, nact, lo, hi, step, drivers, rho_only, use_source, tspec,
                            sspec, eps[e], beta[e], False, agent_rng, acts2, speeds2, fidx2, fval2, fk2, q2)
                if learn:
                    bad = _learn(W, r, bootstrap, acts, fidx, fval, fk, acts2, q2, lp, drivers, tf, ta, te, tn, pos)
                    if bad:
                        out[e, STEPS] = steps
                        out[e, TERM] = code
                        out[e, BAD_AGENT] = bad
                        return e
            if done:
                out[e, STEPS] = steps
                out[e, TERM] = code
                break
            for i in range(3):
                acts[i] = acts2[i]
                speeds[i] = speeds2[i]
                fk[i] = fk2[i]
                for j in range(fk2[i]):
                    fidx[i, j] = fidx2[i, j]
                    fval[i, j] = fval2[i, j]
    return len(eps)


class CompiledTrainer:
    """Runs a :class:`DecentralizedLearner` on the :class:`KinematicSimulator` in compiled chunks."""

    def __init__(self, learner: DecentralizedLearner, simulator: Simulator):
        self.learner, self.simulator = learner, simulator
        self.traces = sarsa.SparseTraces(learner.n_features, learner.grids.shape[1])
        c = learner.cfg
        self.lp = np.array([c.alpha, c.gamma, c.lam, c.trace_cutoff,
                            float(c.bootstrap_terminal), float(c.reset_traces)])
        self.drivers = np.array(learner.drivers, dtype=np.int64)
        self.rho_only = {learn: np.array(learner.rho_only_agents(learn), dtype=np.bool_) for learn in (True, False)}
        self.source_spec = learner.source.kernel_spec() if learner._needs_source else np.zeros(5)

    @staticmethod
    def build(learner: DecentralizedLearner, simulator: Simulator) -> "CompiledTrainer | None":
        """Whole compiled episodes on the kinematic simulator; compiled agents stepping any other
        simulator; None (the reference path) when a transfer or source has no kernel spec."""
        if not isinstance(learner.transfer, _SpecTransfer) or type(learner.transfer).select is not _SpecTransfer.select:
            return None
        if learner._needs_source and not (isinstance(learner.source, LinearSource)
                                          and type(learner.source).speeds is LinearSource.speeds):
            return None
        if type(simulator) is KinematicSimulator:
            return CompiledTrainer(learner, simulator)
        return StepTrainer(learner, simulator)

    def begin_run(self) -> None:
        t = self.traces
        t.tn[:] = 0
        t.pos[:] = -1

    def run(self, eps: np.ndarray, beta: np.ndarray, learn: bool, agent_rng) -> np.ndarray:
        L, S, t = self.learner, self.simulator, self.traces
        out = np.zeros((len(eps), N_STATS))
        done = run_episodes(
            S.kernel_spec(), L.fspec, L.W, L.grids, L.n_actions, L.grid_lo, L.grid_hi, L.grid_step,
            self.drivers, self.rho_only[learn], L._needs_source, L.transfer.kernel_spec(), self.source_spec, self.lp,
            t.tf, t.ta, t.te, t.tn, t.pos, np.ascontiguousarray(eps, dtype=np.float64),
            np.ascontiguousarray(beta, dtype=np.float64), learn, S.np_random, agent_rng, out)
        return out[: done + (1 if done < len(eps) else 0)]


class StepTrainer(CompiledTrainer):
    """Compiled agents (choice and update per step) driving a simulator written in Python.

    The episode loop is the generic one (``dribble.runner.generic_episodes``); only the learner's
    side is compiled, with the same functions as the whole-episode kernel.
    """

    def run(self, eps, beta, learn, agent_rng):
        from dribble.runner import generic_episodes

        return generic_episodes(self.simulator, _CompiledAgents(self, agent_rng), eps, beta, learn)


class _CompiledAgents:
    """The learner interface of :class:`DecentralizedLearner`, one compiled call per step."""

    def __init__(self, trainer: StepTrainer, rng):
        L = trainer.learner
        self.t, self.L, self.rng = trainer, L, rng
        k = feat.max_active(L.fspec)
        self.cur = [np.zeros(3, dtype=np.int64), np.zeros(3), np.zeros((3, k), dtype=np.int64), np.zeros((3, k)),
                    np.zeros(3, dtype=np.int64)]
        self.nxt = [np.zeros_like(a) for a in self.cur]
        self.q = np.zeros((3, L.grids.shape[1]))

    def _choose(self, obs, first, buf):
        L = self.L
        acts, speeds, fidx, fval, fk = buf
        _choose(np.asarray(obs, dtype=np.float64), L.fspec, L.W, L.grids, L.n_actions, L.grid_lo, L.grid_hi,
                L.grid_step, self.t.drivers, self.t.rho_only[self.learn], L._needs_source, L.transfer.kernel_spec(),
                self.t.source_spec, self.eps, self.beta, first, self.rng, acts, speeds, fidx, fval, fk, self.q)
        return speeds.copy()

    def _learn(self, r, bootstrap):
        tr, c, n = self.t.traces, self.cur, self.nxt
        _learn(self.L.W, np.asarray(r, dtype=np.float64), bootstrap, c[0], c[2], c[3], c[4], n[0], self.q,
               self.t.lp, self.t.drivers, tr.tf, tr.ta, tr.te, tr.tn, tr.pos)

    def policy(self):
        return self.L.policy()

    def begin_episode(self, obs, eps, beta, learn):
        self.eps, self.beta, self.learn = eps, beta, learn
        if learn and self.L.cfg.reset_traces:
            for i in range(3):
                sarsa.clear(i, self.t.traces.tf, self.t.traces.ta, self.t.traces.tn, self.t.traces.pos)
        return self._choose(obs, True, self.cur)

    def step(self, obs, rewards):
        speeds = self._choose(obs, False, self.nxt)
        if self.learn:
            self._learn(rewards, True)
        self.cur, self.nxt = self.nxt, self.cur
        return speeds

    def end_episode(self, obs, rewards, terminated):
        if not self.learn:
            return
        bootstrap = not (terminated and not self.L.cfg.bootstrap_terminal)
        if bootstrap:
            self._choose(obs, False, self.nxt)
        self._learn(rewards, bootstrap)
