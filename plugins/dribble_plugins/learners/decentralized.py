"""Learners over three agents (vx, vy, vtheta) sharing one state.

``decentralized`` (DL): three independent SARSA(lambda) agents, each with its own reward
(MODEL.md, Learning), optionally guided by a transfer method and a source.
``rl_flc``: the RL-FLC baseline: vx from a SARSA agent on rho alone, vy and vtheta from the
sigmoid alignment controller.
``source_only``: the source drives all three speeds (no learning), for Table 2's source rows.

This module is the reference path: it drives the plugins step by step through their Python
interfaces, with dense traces. ``compiled`` hands the same learner to the fast path when every
plugin of the job has a kernel spec.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dribble.config import ConfigError, Grid, PluginConfig, field, nonneg, one_of, positive, unit_closed, unit_open_closed
from dribble.interfaces import Learner
from dribble.registry import register

from .. import sources
from ..selection import round_index
from . import features as feat
from . import sarsa

RL, SOURCE, ALIGN = 0, 1, 2  # who drives an agent's speed


@dataclass
class ActionGrids:
    vx: Grid = field(factory=lambda: Grid(0.0, 100.0, 17), doc="vx actions (mm/s)")
    vy: Grid = field(factory=lambda: Grid(-40.0, 40.0, 17), doc="vy actions (mm/s)")
    vtheta: Grid = field(factory=lambda: Grid(-40.0, 40.0, 17), doc="vtheta actions (deg/s)")


@dataclass
class StateGrids:
    rho: Grid = field(factory=lambda: Grid(0.0, 600.0, 13), doc="rho cells or centres (mm)")
    gamma: Grid = field(factory=lambda: Grid(-30.0, 30.0, 7), doc="gamma cells or centres (deg)")
    phi: Grid = field(factory=lambda: Grid(-30.0, 30.0, 7), doc="phi cells or centres (deg)")


def _positive_int(v) -> str | None:
    return None if isinstance(v, int) and not isinstance(v, bool) and v > 0 else "an integer > 0"


@dataclass
class DecentralizedConfig(PluginConfig):
    name: str = "decentralized"
    episodes: int = field(2000, check=_positive_int, doc="training episodes K per run")
    alpha: float = field(0.5, check=unit_open_closed, doc="learning rate")
    gamma: float = field(1.0, check=unit_closed, doc="discount")
    lam: float = field(0.9, check=unit_closed, doc="trace decay lambda")
    eps_kappa: float = field(23.965858, check=nonneg, doc="eps_k = exp(-(k - eps_offset) kappa / K); 8 ln 20")
    eps_offset: int = field(1, check=lambda v: None if v in (0, 1) else "0 or 1",
                            doc="1: the original's (k - 1); 0: the paper's k")
    # The original keeps every trace (dense, never dropped). Below 1e-10 what a trace can still add,
    # 1e-10 * alpha * |delta| / (1 - gamma * lambda) at most, changes nothing measurable (1e-13 gives the
    # same curves); the earlier 1e-4 did: DL's late %t_FS 21.8 against 16.7 on 100 runs (README).
    trace_cutoff: float = field(1e-10, check=nonneg, doc="traces below this are dropped (both paths)")
    reset_traces: bool = field(False, doc="clear traces at each episode start (textbook); the original keeps them")
    bootstrap_terminal: bool = field(True, doc="bootstrap on the terminal state, as the original; false: textbook")
    features: str = field("onehot", check=one_of("onehot", "rbf"))
    state: StateGrids = field(factory=StateGrids)
    rbf_sigma: float = field(0.5, check=positive, doc="RBF width in grid spacings")
    rbf_neighbours: int = field(3, check=_positive_int, doc="RBF centres kept per dimension (>= grid size: dense)")
    actions: ActionGrids = field(factory=ActionGrids)

    def check(self, prefix: str) -> None:
        if self.features == "rbf" and self.rbf_neighbours < 2:
            raise ConfigError(f"{prefix}.rbf_neighbours", self.rbf_neighbours, "at least 2 with rbf features")


@register("learner", "decentralized", DecentralizedConfig)
class DecentralizedLearner(Learner):
    """Three SARSA(lambda) agents with shared state and own rewards (DL, CoSh, NASh)."""

    drivers = (RL, RL, RL)
    rho_only = (False, False, False)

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

    # -- the run ---------------------------------------------------------------------------
    def begin_run(self, rng):
        self.rng = rng
        self.W = np.ascontiguousarray(self.q_init.initial(self.W.shape), dtype=np.float64)
        self.E = np.zeros_like(self.W)

    def policy(self):
        return {"W": self.W, "fspec": self.fspec, "grids": self.grids, "n_actions": self.n_actions}

    def load_policy(self, arrays):
        if arrays["W"].shape != self.W.shape:
            raise ValueError(f"policy table shape {arrays['W'].shape} does not fit this learner {self.W.shape}")
        self.W = np.array(arrays["W"], dtype=np.float64)
        self.E = np.zeros_like(self.W)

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
        if terminated and not self.cfg.bootstrap_terminal:
            self._update(rewards, None, None, False)
        else:
            acts, _, _, qs = self._choose(obs)
            self._update(rewards, acts, qs, True)

    # -- the fast path ---------------------------------------------------------------------
    def compiled(self, simulator):
        from .. import fast

        return fast.CompiledTrainer.build(self, simulator)


@dataclass
class RLFLCConfig(DecentralizedConfig):
    name: str = "rl_flc"
    test_lookup: str = field("full", check=one_of("full", "rho"),
                             doc="the test protocol looks the vx table up at the full observed state (full, as "
                                 "the original's test of Table 2) or at (rho, 0, 0) as it was learned (rho)")


@register("learner", "rl_flc", RLFLCConfig)
class RLFLCLearner(DecentralizedLearner):
    """RL-FLC: vx learned on rho alone (gamma, phi held at 0), vy/vtheta by the alignment controller.

    The original's test indexed the 1-D table with the real gamma and phi (``test_lookup=full``): off
    the centre cells its rows are still Q's initial values, whose greedy choice is vx = 0."""

    drivers = (RL, ALIGN, ALIGN)
    rho_only = (True, False, False)

    def rho_only_agents(self, learn: bool) -> tuple[bool, bool, bool]:
        if learn or self.cfg.test_lookup == "rho":
            return self.rho_only
        return (False, False, False)


@dataclass
class SourceOnlyConfig(DecentralizedConfig):
    name: str = "source_only"


@register("learner", "source_only", SourceOnlyConfig)
class SourceOnlyLearner(DecentralizedLearner):
    """The source drives every speed (mapped to the nearest action); nothing is learned."""

    drivers = (SOURCE, SOURCE, SOURCE)

    def trains(self):
        return False
