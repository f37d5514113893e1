"""Learners over three agents (vx, vy, vtheta) sharing one state.

``decentralized`` (DL): three independent SARSA(lambda) agents, each with its own reward
(MODEL.md, Learning), optionally guided by a transfer method and a source.
``rl_flc``: the RL-FLC baseline: vx from a SARSA agent on rho alone, vy and vtheta from the
sigmoid alignment controller.
``source_only``: the source drives all three speeds (no learning), for Table 2's source rows.

The Python methods here are the reference path: they drive the plugins step by step through
their interfaces, with dense traces. ``compiled`` hands the same learner to its kernel
(:mod:`.kernel`) when the transfer and the source (if used) have kernels
(``dribble.interfaces.has_kernel``): whole compiled episodes on a simulator with one, compiled
agents stepping a simulator written in Python otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dribble import protocol
from dribble.config import field, one_of
from dribble.interfaces import Learner, has_kernel
from dribble.registry import register

from ... import sources
from ...kernel_check import compile_episodes
from ...selection import round_index
from .. import features as feat
from .. import sarsa
from ..config import SarsaConfig
from . import kernel, spec
from .spec import ALIGN, RL, SOURCE


@dataclass
class DecentralizedConfig(SarsaConfig):
    name: str = "decentralized"


@register("learner", "decentralized", DecentralizedConfig)
class DecentralizedLearner(Learner):
    """Three SARSA(lambda) agents with shared state and own rewards (DL, CoSh, NASh)."""

    label = "DL"
    drivers = (RL, RL, RL)
    rho_only = (False, False, False)

    @classmethod
    def action_grids(cls, cfg):
        return cfg.actions.speeds()

    def __init__(self, cfg, *, q_init, transfer, source):
        super().__init__(cfg, q_init=q_init, transfer=transfer, source=source)
        grids = (cfg.actions.vx, cfg.actions.vy, cfg.actions.vtheta)
        self.n_actions = np.array([g.n for g in grids], dtype=np.int64)
        self.grids = np.zeros((3, int(self.n_actions.max())))
        self.grid_lo = np.array([g.min for g in grids])
        self.grid_hi = np.array([g.max for g in grids])
        self.grid_step = np.array([g.step for g in grids])
        for i, g in enumerate(grids):
            self.grids[i, : g.n] = np.linspace(g.min, g.max, g.n)
        s = cfg.state
        self.fspec = feat.spec(cfg.features, (s.rho, s.gamma, s.phi), cfg.rbf_sigma, cfg.rbf_neighbours)
        self.n_features = feat.n_features(self.fspec)
        self.k_max = feat.max_active(self.fspec)
        self.W = np.zeros((3, self.n_features, self.grids.shape[1]))
        self.rng = np.random.default_rng()
        self._fresh_traces()

    # -- the run ---------------------------------------------------------------------------
    def begin_run(self, rng):
        self.rng = rng
        self.W = np.ascontiguousarray(self.q_init.initial(self.W.shape), dtype=np.float64)
        self._fresh_traces()

    def _fresh_traces(self):
        """Dense traces (eager reference path), or the lazy traces both paths share (made when first used:
        they hold every (feature, action) pair, so a job's memory check comes before they fill memory)."""
        self.E = np.zeros_like(self.W)
        self._traces = None

    @property
    def traces(self):
        if self._traces is None and self.lazy:
            self._traces = sarsa.sparse_traces(3, self.n_features, self.W.shape[2], lazy=True)
        return self._traces

    @property
    def lazy(self) -> bool:
        return self.cfg.trace_update == "lazy"

    def table(self) -> np.ndarray:
        """The Q tables the agents read: W, with the lazy update's pending shares."""
        return sarsa.lazy_table(self.W, self._traces) if self.lazy and self._traces is not None else self.W

    def policy(self):
        return {"W": self.table(), "fspec": feat.as_array(self.fspec), "grids": self.grids,
                "n_actions": self.n_actions}

    def load_policy(self, arrays):
        if arrays["W"].shape != self.W.shape:
            raise ValueError(f"policy table shape {arrays['W'].shape} does not fit this learner {self.W.shape}")
        self.W = np.array(arrays["W"], dtype=np.float64)
        self._fresh_traces()

    # -- one agent's choice ----------------------------------------------------------------
    def _source_index(self, i, src_speeds):
        v = min(max(src_speeds[i], self.grid_lo[i]), self.grid_hi[i])
        return round_index((v - self.grid_lo[i]) / self.grid_step[i], int(self.n_actions[i]))

    def _choose(self, obs):
        """Actions of the three agents at ``obs``: (indices, speeds, features, Q rows)."""
        src = self.source.speeds(obs) if self._needs_source else None
        align = np.zeros(3)
        if ALIGN in self.drivers:
            sources.alignment_speeds(obs, align)
        acts, speeds, feats, qs = [], np.zeros(3), [], []
        for i in range(3):
            n = int(self.n_actions[i])
            if self.drivers[i] == ALIGN:
                acts.append(-1)
                speeds[i] = min(max(align[i], self.grid_lo[i]), self.grid_hi[i])
                feats.append(None)
                qs.append(None)
                continue
            if self.drivers[i] == SOURCE:
                a = self._source_index(i, src)
                acts.append(a)
                speeds[i] = self.grids[i, a]
                feats.append(None)
                qs.append(None)
                continue
            o = np.array([obs[0], 0.0, 0.0]) if self.lookup_rho_only[i] else obs
            idx = np.zeros(self.k_max, dtype=np.int64)
            val = np.zeros(self.k_max)
            k = feat.features(self.fspec, o, idx, val)
            q = np.zeros(n)
            if self.lazy:
                sarsa.lazy_q_values(self.W, self.traces, i, idx, val, k, n, q)
            else:
                sarsa.q_values(self.W, i, idx, val, k, n, q)
            s_i = self._source_index(i, src) if src is not None else -1
            a = int(self.transfer.select(q, s_i, self.eps, self.beta, self.first, self.rng))
            acts.append(a)
            speeds[i] = self.grids[i, a]
            feats.append((idx, val, k))
            qs.append(q)
        self.first = False
        return acts, speeds, feats, qs

    def rho_only_agents(self, learn: bool) -> tuple[bool, bool, bool]:
        """Which agents look their table up at (rho, 0, 0) rather than at the observed state, when
        learning (``learn``) or in the test protocol."""
        return self.rho_only

    @property
    def _needs_source(self):
        return SOURCE in self.drivers or (RL in self.drivers and self.transfer.uses_source)

    # -- the episode -----------------------------------------------------------------------
    def begin_episode(self, obs, eps, beta, learn):
        self.eps, self.beta, self.learn, self.first = eps, beta, learn, True
        self.lookup_rho_only = self.rho_only_agents(learn)
        if learn and self.cfg.reset_traces:
            self.E[:] = 0.0
            if self.lazy:
                for i in range(3):
                    sarsa.lazy_clear(i, self.W, self.traces)
        self.acts, speeds, self.feats, _ = self._choose(obs)
        return speeds

    def _update(self, rewards, acts_next, qs_next, bootstrap):
        c = self.cfg
        gl = c.gamma * c.lam
        for i in range(3):
            if self.drivers[i] != RL:
                continue
            idx, val, k = self.feats[i]
            a = self.acts[i]
            target = rewards[i] + c.gamma * qs_next[i][acts_next[i]] if bootstrap else rewards[i]
            if self.lazy:
                delta = target - sarsa.lazy_q_value(self.W, self.traces, i, idx, val, k, a)
                sarsa.lazy_mark(i, self.W, idx, val, k, a, self.traces)
                sarsa.lazy_apply(i, self.W, c.alpha * delta, gl, c.trace_cutoff, self.traces)
                continue
            delta = target - sarsa.q_value(self.W, i, idx, val, k, a)
            sarsa.dense_update(self.W, self.E, i, idx, val, k, a, c.alpha * delta, gl, c.trace_cutoff)

    def step(self, obs, rewards):
        acts, speeds, feats, qs = self._choose(obs)
        if self.learn:
            self._update(rewards, acts, qs, True)
        self.acts, self.feats = acts, feats
        return speeds

    def end_episode(self, obs, rewards, terminated):
        if not self.learn:
            return
        if sarsa.bootstraps(terminated, self.cfg.bootstrap_terminal):
            acts, _, _, qs = self._choose(obs)
            self._update(rewards, acts, qs, True)
        else:
            self._update(rewards, None, None, False)

    # -- the fast path ---------------------------------------------------------------------
    def compiled(self, simulator):
        return CompiledTrainer.build(self, simulator)

    # -- the method ----------------------------------------------------------------------------
    def method_base(self) -> str:
        """DL alone; with a transfer, the transfer's name: CoSh, NASh."""
        return self.transfer.describe()["label"] or self.label

    def method_family(self) -> str:
        return self.method_base()


@dataclass
class RLFLCConfig(SarsaConfig):
    name: str = "rl_flc"
    test_lookup: str = field("full", check=one_of("full", "rho"),
                             doc="the test protocol looks the vx table up at the full observed state (full, as "
                                 "the original's test of Table 2) or at (rho, 0, 0) as it was learned (rho)")


@register("learner", "rl_flc", RLFLCConfig)
class RLFLCLearner(DecentralizedLearner):
    """RL-FLC: vx learned on rho alone (gamma, phi held at 0), vy/vtheta by the alignment controller.

    The original's test indexed the 1-D table with the real gamma and phi (``test_lookup=full``): off
    the centre cells its rows are still Q's initial values, whose greedy choice is vx = 0."""

    label = "RL-FLC"
    drivers = (RL, ALIGN, ALIGN)
    rho_only = (True, False, False)

    def rho_only_agents(self, learn: bool) -> tuple[bool, bool, bool]:
        if learn or self.cfg.test_lookup == "rho":
            return self.rho_only
        return (False, False, False)

    def method_label(self) -> str:
        return self.label

    def method_family(self) -> str:
        return self.label


@dataclass
class SourceOnlyConfig(SarsaConfig):
    name: str = "source_only"


@register("learner", "source_only", SourceOnlyConfig)
class SourceOnlyLearner(DecentralizedLearner):
    """The source drives every speed (mapped to the nearest action); nothing is learned."""

    drivers = (SOURCE, SOURCE, SOURCE)

    def trains(self):
        return False

    def method_label(self) -> str:
        """The source is the method: "Best source", "Fast source"."""
        return self.source.describe()["label"]

    def method_family(self) -> str:
        return "source"


# -- the compiled paths ------------------------------------------------------------------------

class CompiledTrainer:
    """Runs a :class:`DecentralizedLearner` in compiled chunks of whole episodes on a simulator
    with a kernel spec (``dribble.protocol.run_episodes`` compiled, :func:`.kernel.run_chunk`)."""

    def __init__(self, learner: DecentralizedLearner, simulator):
        self.learner, self.simulator = learner, simulator
        n_max = learner.grids.shape[1]
        self.traces = None if learner.lazy else sarsa.sparse_traces(3, learner.n_features, n_max)
        self.buffers = spec.buffers(learner.k_max, n_max)
        self.drivers = np.array(learner.drivers, dtype=np.int64)
        self.rho_only = {learn: np.array(learner.rho_only_agents(learn), dtype=np.bool_) for learn in (True, False)}
        self.params = sarsa.params(learner.cfg)

    @staticmethod
    def build(learner: DecentralizedLearner, simulator) -> "CompiledTrainer | None":
        """Whole compiled episodes when the simulator has a kernel; compiled agents stepping it
        otherwise; None (the reference path) when the transfer or the source it uses has none.
        The kernel is compiled (or loaded) here: a record that cannot compile is a ConfigError."""
        if not has_kernel(learner.transfer) or (learner._needs_source and not has_kernel(learner.source)):
            return None
        trainer = CompiledTrainer(learner, simulator) if has_kernel(simulator) else StepTrainer(learner, simulator)
        trainer.compile()
        return trainer

    def kernel_plugins(self) -> dict:
        """The plugins whose records the agents hold, by kind."""
        L = self.learner
        return {"transfer": L.transfer, **({"source": L.source} if L._needs_source else {})}

    def compile(self) -> None:
        S = self.simulator
        compile_episodes(kernel.run_chunk, S.kernel_spec(), S.np_random, self.agents(True),
                         {"simulator": S, **self.kernel_plugins()})

    def begin_run(self) -> None:
        if self.traces is not None:
            sarsa.reset_traces(self.traces)

    def agents(self, learn: bool) -> spec.Agents:
        """The kernel's record of the learner's current tables (``W`` is replaced by each run)."""
        L = self.learner
        source = L.source.kernel_spec() if L._needs_source else sources.NO_SOURCE
        return spec.Agents(L.fspec, L.W, L.grids, L.n_actions, L.grid_lo, L.grid_hi, L.grid_step, self.drivers,
                           self.rho_only[learn], bool(L._needs_source), L.transfer.kernel_spec(), source, self.params,
                           L.traces if L.lazy else self.traces, **self.buffers)

    def run(self, eps: np.ndarray, beta: np.ndarray, learn: bool, agent_rng) -> np.ndarray:
        S = self.simulator
        out = np.zeros((len(eps), protocol.N_STATS))
        done = kernel.run_chunk(S.kernel_spec(), S.np_random, self.agents(learn), agent_rng,
                                np.ascontiguousarray(eps, dtype=np.float64), np.ascontiguousarray(beta, dtype=np.float64),
                                bool(learn), out, *protocol.buffers())
        return out[: done + (1 if done < len(eps) else 0)]


class StepTrainer(CompiledTrainer):
    """Compiled agents (one call per hook) driving a simulator written in Python: the episode
    protocol runs in Python (``dribble.protocol.run_episodes``) with the simulator as its world."""

    def compile(self) -> None:
        kernel.compile_hooks(self.agents(True), self.kernel_plugins())

    def run(self, eps, beta, learn, agent_rng):
        out = np.zeros((len(eps), protocol.N_STATS))
        done = protocol.run_episodes(protocol.SimulatorWorld(self.simulator), self.simulator.np_random,
                                     kernel.StepAgents(self.agents(learn)), agent_rng,
                                     np.ascontiguousarray(eps, dtype=np.float64),
                                     np.ascontiguousarray(beta, dtype=np.float64), bool(learn), out)
        return out[: done + (1 if done < len(eps) else 0)]
