"""``learner=centralized``: one SARSA(lambda) agent over the joint action (vx, vy, vtheta).

The alternative the paper argues against (section 3, "Why a D-RL scheme?"): a single learner
whose action is the combination of the three speed components, so it searches an exponentially
larger action space, 17^3 = 4913 joint actions per state in the original profile (21^3 = 9261 in
the paper's) against 3 x 17 for the decentralized agents, with a Q table as many times larger.

- Joint action a = (a_x * n_y + a_y) * n_theta + a_theta over the learner's three action grids.
- Reward: the sum r_x + r_y + r_theta of the three agents' rewards. The decentralized agents each
  maximize their own term; the sum is the single objective they serve together (and the quantity
  the best-run rule ranks runs by), so it is the fair target for one agent doing all their work.
- The update is the decentralized agents' SARSA(lambda) with replacing traces
  (:mod:`.sarsa`), the same features and the same exploration schedule: every config field of
  ``learner=decentralized`` means the same here.
- Transfer acts on the joint action: ``cosh`` takes the source's joint action (its three indices
  combined) with probability beta. ``nash`` is refused: it perturbs an index by whole action bins,
  and a flattened joint index has no such order. Plain-Python transfers receive the joint Q row
  and the source's joint index.

Two paths give bit-identical tables: the plain-Python methods below (the reference path, used
for any plugin without a kernel spec) and the compiled whole-episode kernel (:mod:`.kernel`),
used when the simulator, the transfer and (if used) the source have kernel specs. Both call the
same ``register_jitable`` model, feature, trace and selection functions and draw the same random
numbers in the same order; the reference path keeps its traces in a dict, the kernel in the
sparse list of :mod:`..sarsa`, with the same cutoff.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dribble import protocol
from dribble.config import ConfigError, field
from dribble.interfaces import Learner, has_kernel
from dribble.registry import register

from ... import sources
from ...kernel_check import compile_episodes
from ...selection import round_index
from ...transfers import NASh
from .. import features as feat
from .. import sarsa
from ..config import SarsaConfig
from . import kernel, spec


@dataclass
class CentralizedConfig(SarsaConfig):
    name: str = "centralized"
    trace_update: str = field("eager", check=lambda v: None if v == "eager" else (
        "eager with learner=centralized (the lazy update is the decentralized learners')"),
        doc="eager only: the lazy update is the decentralized learners'")


def trace_capacity(k_max: int, gl: float, cutoff: float, n_features: int, n_joint: int) -> int:
    """Most traces alive at once: each step marks at most ``k_max`` (feature values <= 1), and a
    trace marked ``j`` updates ago is gl^(j+1) at most, dropped below ``cutoff``. Without decay
    (gl >= 1, gl <= 0 or no cutoff) every (feature, action) pair may stay: the whole table."""
    full = n_features * n_joint
    if not (0.0 < gl < 1.0) or cutoff <= 0.0:
        return full
    alive = math.floor(math.log(cutoff) / math.log(gl)) + 3  # +1 marking, +1 current, +1 rounding
    return int(min(full, max(alive, 1) * k_max))


@register("learner", "centralized", CentralizedConfig)
class CentralizedLearner(Learner):
    """One SARSA(lambda) agent choosing all three speeds at once (reward: r_x + r_y + r_theta)."""

    label = "Centralized"

    @classmethod
    def action_grids(cls, cfg):
        return cfg.actions.speeds()

    def __init__(self, cfg, *, q_init, transfer, source):
        super().__init__(cfg, q_init=q_init, transfer=transfer, source=source)
        if cfg.trace_update != "eager":
            raise ConfigError("learner.trace_update", cfg.trace_update,
                              "eager with learner=centralized (the lazy update is the decentralized learners')")
        if isinstance(transfer, NASh):
            raise ConfigError("transfer.name", transfer.plugin_name,
                              "none, cosh or a plain-Python transfer with learner=centralized (NASh perturbs an "
                              "action by whole bins; a joint action index has no such order)")
        grids = (cfg.actions.vx, cfg.actions.vy, cfg.actions.vtheta)
        self.n_actions = np.array([g.n for g in grids], dtype=np.int64)
        self.n_joint = int(np.prod(self.n_actions))
        self.grids = np.zeros((3, int(self.n_actions.max())))
        for i, g in enumerate(grids):
            self.grids[i, : g.n] = np.linspace(g.min, g.max, g.n)
        self.grid_lo = np.array([g.min for g in grids])
        self.grid_hi = np.array([g.max for g in grids])
        self.grid_step = np.array([g.step for g in grids])
        s = cfg.state
        self.fspec = feat.spec(cfg.features, (s.rho, s.gamma, s.phi), cfg.rbf_sigma, cfg.rbf_neighbours)
        self.n_features = feat.n_features(self.fspec)
        self.k_max = feat.max_active(self.fspec)
        self.W = np.zeros((1, self.n_features, self.n_joint))
        self.traces: dict[tuple[int, int], float] = {}
        self.rng = np.random.default_rng()

    # -- the run ---------------------------------------------------------------------------
    def begin_run(self, rng):
        self.rng = rng
        self.W = np.ascontiguousarray(self.q_init.initial(self.W.shape), dtype=np.float64)
        self.traces = {}

    def policy(self):
        return {"W": self.W, "fspec": feat.as_array(self.fspec), "grids": self.grids, "n_actions": self.n_actions}

    def load_policy(self, arrays):
        if arrays["W"].shape != self.W.shape:
            raise ValueError(f"policy table shape {arrays['W'].shape} does not fit this learner {self.W.shape}")
        self.W = np.array(arrays["W"], dtype=np.float64)
        self.traces = {}

    # -- the joint action ------------------------------------------------------------------
    def joint_index(self, ax: int, ay: int, ath: int) -> int:
        return (ax * int(self.n_actions[1]) + ay) * int(self.n_actions[2]) + ath

    def components(self, a: int) -> tuple[int, int, int]:
        ny, nth = int(self.n_actions[1]), int(self.n_actions[2])
        return a // (ny * nth), (a // nth) % ny, a % nth

    def _source_index(self, src_speeds) -> int:
        """The source's three speeds, each clipped and mapped to its nearest action, as one joint index."""
        ind = []
        for i in range(3):
            v = min(max(src_speeds[i], self.grid_lo[i]), self.grid_hi[i])
            ind.append(round_index((v - self.grid_lo[i]) / self.grid_step[i], int(self.n_actions[i])))
        return self.joint_index(*ind)

    def _choose(self, obs):
        """The joint action at ``obs``: (index, speeds, features, Q row)."""
        idx = np.zeros(self.k_max, dtype=np.int64)
        val = np.zeros(self.k_max)
        k = feat.features(self.fspec, obs, idx, val)
        q = np.zeros(self.n_joint)
        sarsa.q_values(self.W, 0, idx, val, k, self.n_joint, q)
        src = self._source_index(self.source.speeds(obs)) if self.transfer.uses_source else -1
        a = int(self.transfer.select(q, src, self.eps, self.beta, self.first, self.rng))
        self.first = False
        speeds = np.array([self.grids[i, c] for i, c in enumerate(self.components(a))])
        return a, speeds, (idx, val, k), q

    # -- the episode (reference path) ------------------------------------------------------
    def begin_episode(self, obs, eps, beta, learn):
        self.eps, self.beta, self.learn, self.first = eps, beta, learn, True
        if learn and self.cfg.reset_traces:
            self.traces = {}
        self.act, speeds, self.feat, _ = self._choose(obs)
        return speeds

    def _update(self, rewards, a_next, q_next, bootstrap):
        """SARSA(lambda) on the summed reward; replacing traces kept as {(feature, action): e}."""
        c = self.cfg
        reward = rewards[0] + rewards[1] + rewards[2]
        idx, val, k = self.feat
        target = reward + c.gamma * q_next[a_next] if bootstrap else reward
        delta = target - sarsa.q_value(self.W, 0, idx, val, k, self.act)
        for j in range(k):
            self.traces[(int(idx[j]), self.act)] = float(val[j])
        ad = c.alpha * delta
        gl = c.gamma * c.lam
        for (f, a), e in list(self.traces.items()):
            self.W[0, f, a] += ad * e
            e = e * gl
            if e < c.trace_cutoff:
                del self.traces[(f, a)]
            else:
                self.traces[(f, a)] = e

    def step(self, obs, rewards):
        act, speeds, features, q = self._choose(obs)
        if self.learn:
            self._update(rewards, act, q, True)
        self.act, self.feat = act, features
        return speeds

    def end_episode(self, obs, rewards, terminated):
        if not self.learn:
            return
        if sarsa.bootstraps(terminated, self.cfg.bootstrap_terminal):
            act, _, _, q = self._choose(obs)
            self._update(rewards, act, q, True)
        else:
            self._update(rewards, None, None, False)

    # -- the fast path ---------------------------------------------------------------------
    def compiled(self, simulator):
        return CompiledCentralized.build(self, simulator)

    def method_base(self) -> str:
        t = self.transfer.describe()["label"]
        return f"{self.label} {t}" if t else self.label


class CompiledCentralized:
    """Runs a :class:`CentralizedLearner` in compiled chunks of whole episodes."""

    def __init__(self, learner: CentralizedLearner, simulator):
        self.learner, self.simulator = learner, simulator
        c = learner.cfg
        cap = trace_capacity(learner.k_max, c.gamma * c.lam, c.trace_cutoff, learner.n_features, learner.n_joint)
        # int32 halves the one table-sized array of the trace list (a position is < cap <= 2^31)
        self.traces = sarsa.sparse_traces(1, learner.n_features, learner.n_joint, cap, position_dtype=np.int32)
        self.buffers = spec.buffers(learner.k_max, learner.n_joint)
        self.params = sarsa.params(c)

    @classmethod
    def build(cls, learner: CentralizedLearner, simulator) -> "CompiledCentralized | None":
        """The fast path when the simulator, the transfer and (if used) the source have kernels; the
        kernel is compiled (or loaded) here: a record that cannot compile is a ConfigError."""
        plugins = {"simulator": simulator, "transfer": learner.transfer}
        if learner.transfer.uses_source:
            plugins["source"] = learner.source
        if not all(map(has_kernel, plugins.values())):
            return None
        trainer = cls(learner, simulator)
        compile_episodes(kernel.run_chunk, simulator.kernel_spec(), simulator.np_random, trainer.agents(), plugins)
        return trainer

    def begin_run(self) -> None:
        sarsa.reset_traces(self.traces)

    def agents(self) -> spec.Agents:
        L = self.learner
        use_source = bool(L.transfer.uses_source)
        source = L.source.kernel_spec() if use_source else sources.NO_SOURCE
        return spec.Agents(L.fspec, L.W, L.grids, L.n_actions, L.grid_lo, L.grid_hi, L.grid_step, use_source,
                           L.transfer.kernel_spec(), source, self.params, self.traces, **self.buffers)

    def run(self, eps: np.ndarray, beta: np.ndarray, learn: bool, agent_rng) -> np.ndarray:
        S = self.simulator
        out = np.zeros((len(eps), protocol.N_STATS))
        done = kernel.run_chunk(S.kernel_spec(), S.np_random, self.agents(), agent_rng,
                                np.ascontiguousarray(eps, dtype=np.float64), np.ascontiguousarray(beta, dtype=np.float64),
                                bool(learn), out, *protocol.buffers())
        return out[: done + (1 if done < len(eps) else 0)]
