"""Build a job's plugins from its config and run episodes, on the fast path when there is one.

Both paths are executions of the one episode protocol (``dribble.protocol``): the generic path
runs it in Python, driving any plugins through their interfaces one step at a time; the compiled
path runs it compiled, in chunks of whole episodes. Both return the same raw statistics
(``protocol.STATS`` per episode).
"""
from __future__ import annotations

import dataclasses
import logging
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from . import registry
from .config import ConfigError, from_omegaconf, lookup, refuse_reserved_keys, summarize, validate
from .interfaces import AGENTS, TERMINATIONS, Learner, QInit, Simulator, Source, Transfer, has_kernel
from . import protocol
from .protocol import BAD_AGENT, FAULTS, N_STATS, R_TH, R_X, R_Y, STEPS, TERM
from .schedules import epsilon
from .schema import ENGINES
from .seeding import run_streams

log = logging.getLogger("dribble")


class NumericalError(RuntimeError):
    """A Q value or a measure went NaN or infinite."""


@dataclass
class Plugins:
    simulator: Simulator
    learner: Learner
    q_init: QInit
    transfer: Transfer
    source: Source


def plugin_config(kind: str, node: Any):
    """The registered entry and validated config dataclass of one plugin, from a DictConfig or a dict.

    Only a registered name selects what is built: a ``_target_`` (or another of Hydra's instantiate
    keys) anywhere in the node is refused, so no config can make us import or call other code.
    Every refusal is a :class:`ConfigError` naming the key, the value and what was expected.
    """
    known = ", ".join(registry.names(kind))
    if isinstance(node, DictConfig):
        try:
            node = OmegaConf.to_container(node, resolve=True)
        except Exception as e:  # an interpolation that does not resolve
            key = (getattr(e, "full_key", "") or "").removeprefix(f"{kind}.")
            raise ConfigError(f"{kind}.{key}".rstrip("."), lookup(OmegaConf.to_container(node), key),
                              f"an interpolation that resolves ({summarize(e)})") from e
    if not isinstance(node, dict) or "name" not in node:
        raise ConfigError(kind, node, f"a {kind} config with a 'name' (one of {known})")
    refuse_reserved_keys(node, kind, f"no {{key}}: a {kind} is chosen by its registered name (one of {known}), "
                                     "never by an import path")
    name = node["name"]
    if not isinstance(name, str) or name not in registry.names(kind):
        raise ConfigError(f"{kind}.name", name, f"a registered {kind} (one of {known})")
    entry = registry.get(kind, name)
    try:
        merged = OmegaConf.merge(OmegaConf.structured(entry.config_cls), node)
        cfg = OmegaConf.to_object(merged)
    except Exception as e:  # an unknown key or a wrong type
        err = from_omegaconf(e, prefix=kind, value=lookup(node, getattr(e, "full_key", "") or ""))
        raise (err or ConfigError(kind, name, _schema_message(e))) from e
    validate(cfg, kind)
    return entry, cfg


def _schema_message(e: Exception) -> str:
    """What an OmegaConf error says was expected, as one line without its key/type details."""
    return f"a config matching its schema ({summarize(e)})"


def build(cfg: DictConfig) -> Plugins:
    """Instantiate the five plugins of a job; every config is checked before anything runs."""
    built = {}
    for kind in ("simulator", "q_init", "transfer", "source"):
        entry, pcfg = plugin_config(kind, cfg[kind])
        built[kind] = entry.cls(pcfg)
    entry, lcfg = plugin_config("learner", cfg.learner)
    learner = entry.cls(lcfg, q_init=built["q_init"], transfer=built["transfer"], source=built["source"])
    return Plugins(built["simulator"], learner, built["q_init"], built["transfer"], built["source"])


def at_noise(plugins: Plugins, noise: float) -> Plugins:
    """The plugins with their simulator built again from its config at ``noise`` (the test protocol's
    NOISE): NOISE is config, a built simulator is never changed."""
    sim = plugins.simulator
    sim_cfg = dataclasses.replace(sim.cfg, noise=float(noise))
    validate(sim_cfg, "simulator")
    return dataclasses.replace(plugins, simulator=type(sim)(sim_cfg))


def generic_episodes(sim: Simulator, learner: Learner, eps, beta, learn: bool, start: int = 0,
                     on_step=None) -> np.ndarray:
    """Episodes driven step by step through the plugin interfaces (the reference path): the episode
    protocol in Python, one episode at a time, each checked for non-finite values before the next.
    ``on_step(simulator, speeds, obs, rewards, info)`` sees every step (``protocol.SimulatorWorld``)."""
    out = np.zeros((len(eps), N_STATS))
    world, agents = protocol.SimulatorWorld(sim, on_step), protocol.LearnerAgents(learner)
    eps, beta = np.asarray(eps, dtype=np.float64), np.asarray(beta, dtype=np.float64)
    for e in range(len(eps)):
        protocol.run_episodes(world, sim.np_random, agents, None, eps[e:e + 1], beta[e:e + 1], learn, out[e:e + 1])
        check_finite(learner, out[: e + 1], start)  # stop at the episode whose values went non-finite
    return out


def choose_engine(plugins: Plugins, engine: str):
    """The compiled trainer, or None for the generic path."""
    if engine not in ENGINES:
        raise ConfigError("engine", engine, "one of " + ", ".join(ENGINES))
    if engine == "reference":
        return None
    fast = plugins.learner.compiled(plugins.simulator)
    if fast is None and engine == "fast":
        raise ConfigError("engine", engine, f"plugins with a compiled path, but {no_kernel(plugins)} "
                                            "(use engine=auto or engine=reference)")
    return fast


def no_kernel(plugins: Plugins) -> str:
    """Which plugin keeps a job off the compiled path, e.g. ``transfer 'ppr' has no kernel``."""
    learner = plugins.learner
    if type(learner).compiled is Learner.compiled:
        return f"learner {learner.plugin_name!r} has no compiled path"
    if not has_kernel(plugins.transfer):
        return f"transfer {plugins.transfer.plugin_name!r} has no kernel"
    if plugins.transfer.uses_source and not has_kernel(plugins.source):
        return f"source {plugins.source.plugin_name!r} has no kernel"
    if not has_kernel(plugins.simulator):
        return f"simulator {plugins.simulator.plugin_name!r} has no kernel"
    return f"learner {learner.plugin_name!r} has no compiled path for these plugins"


def engine_line(plugins: Plugins, engine: str, fast) -> str:
    """The path a job runs on and why, one line (logged once per job)."""
    if fast is not None:
        if has_kernel(plugins.simulator):
            return "engine: fast (compiled whole episodes)"
        return (f"engine: fast (compiled agents; simulator {plugins.simulator.plugin_name!r} has no kernel "
                "and steps in Python)")
    if engine == "reference":
        return "engine: reference (engine=reference: step by step through the Python interfaces)"
    return f"engine: reference: {no_kernel(plugins)} (step by step in Python, tens of times slower)"


class Progress:
    """Episode progress of one job: a live line on a terminal, a few log lines otherwise."""

    live = True  # off when several workers share one terminal (their lines would overwrite each other)

    def __init__(self, label: str, total: int):
        self.label, self.total, self.done = label, total, 0
        self.tty = Progress.live and sys.stderr.isatty()
        self.next_log = 0.0
        self.t0 = time.perf_counter()

    def update(self, n: int, stats: np.ndarray) -> None:
        self.done += n
        frac = self.done / max(self.total, 1)
        if len(stats):
            tail = stats[-min(len(stats), 50):]
            t_dp = np.mean(tail[:, STEPS])
            pct = 100.0 * np.sum(tail[:, FAULTS]) / max(np.sum(tail[:, STEPS]), 1)
            extra = f" mean steps {t_dp:6.1f} %t_FS {pct:5.1f}"
        else:
            extra = ""
        msg = f"{self.label}: {self.done}/{self.total} episodes ({frac:4.0%}){extra} {time.perf_counter() - self.t0:6.1f}s"
        if self.tty:
            sys.stderr.write("\r" + msg + ("\n" if self.done >= self.total else ""))
            sys.stderr.flush()
        elif frac >= self.next_log or self.done >= self.total:
            log.info(msg)
            self.next_log = frac + 0.25


def run_episodes(plugins: Plugins, fast, eps, beta, learn: bool, agent_rng, chunk: int,
                 progress: Progress | None = None) -> np.ndarray:
    """Episodes in chunks (progress between them); stops with the episode and agent on NaN/inf."""
    parts = []
    for start in range(0, len(eps), chunk):
        e, b = eps[start:start + chunk], beta[start:start + chunk]
        if fast is not None:
            stats = fast.run(e, b, learn, agent_rng)
        else:
            stats = generic_episodes(plugins.simulator, plugins.learner, e, b, learn, start)
        check_finite(plugins.learner, stats, start)
        parts.append(stats)
        if progress is not None:
            progress.update(len(stats), stats)
    return np.concatenate(parts) if parts else np.zeros((0, N_STATS))


def check_finite(learner: Learner, stats: np.ndarray, start: int) -> None:
    """Stop a run whose Q values or measures went NaN or infinite, naming the episode and the agent.

    ``stats`` holds episodes ``start + 1 ...``. A measure that is not finite (a reward) is named
    first, as the cause; then the agent whose TD error went non-finite (``BAD_AGENT``: compiled
    agents stop the episode there); then the learner's tables (a Python learner's are checked
    after every episode, compiled ones at the end of the chunk). Raising before the
    job writes anything keeps NaN out of every table and policy file.
    """
    rows, cols = np.nonzero(~np.isfinite(stats[:, :TERM]))
    if len(rows):
        e, c = int(rows[0]), int(cols[0])
        what = f"agent {AGENTS[c - R_X]}'s reward" if c in (R_X, R_Y, R_TH) else ("the step count", "the fault count")[c]
        raise NumericalError(f"episode {start + e + 1}: {what} is {stats[e, c]}; stopping before writing results")
    bad = np.nonzero(stats[:, BAD_AGENT])[0]
    if len(bad):
        e = int(bad[0])
        agent = AGENTS[int(stats[e, BAD_AGENT]) - 1]
        raise NumericalError(f"episode {start + e + 1}: agent {agent} produced a non-finite TD error "
                             "(a Q value or a reward went NaN or infinite); stopping before writing results")
    for name, table in learner.policy().items():
        table = np.asarray(table)
        if table.dtype.kind != "f" or np.isfinite(table).all():
            continue
        where = "a learned table"
        if table.ndim > 1 and table.shape[0] == len(AGENTS):
            rows = (~np.isfinite(table.reshape(len(AGENTS), -1))).any(axis=1)
            where = f"agent {AGENTS[int(np.argmax(rows))]}"
        raise NumericalError(f"by episode {start + len(stats)}: {where} has a non-finite "
                             f"{'Q value' if name == 'W' else 'value in ' + repr(name)}; stopping before writing results")


def train(plugins: Plugins, fast, seed: int, run: int, chunk: int, episodes: int | None = None,
          progress: Progress | None = None) -> np.ndarray:
    """Run ``run`` of a configuration from its own streams: the first ``episodes`` of the learner's
    eps schedule (all of them by default), learning, with beta = eps."""
    streams = run_streams(seed, run)
    plugins.simulator.np_random = streams.world
    plugins.learner.begin_run(streams.agents)
    if fast is not None:
        fast.begin_run()
    lc = plugins.learner.cfg
    eps = epsilon(lc.episodes, lc.eps_kappa, lc.eps_offset)[:episodes]
    return run_episodes(plugins, fast, eps, eps, True, streams.agents, chunk, progress)


def run_test_protocol(plugins: Plugins, fast, seed: int, run: int, policy: dict | None, episodes: int,
                      beta_kappa: float, beta_offset: int, chunk: int, progress: Progress | None = None) -> np.ndarray:
    """The paper's test protocol on run ``run``'s test streams: frozen greedy tables (eps = 0, no
    updates) on ``plugins.simulator`` (built at the test's NOISE), beta still decaying over the test episodes."""
    streams = run_streams(seed, run)
    plugins.simulator.np_random = streams.test_world
    plugins.learner.begin_run(streams.test_agents)
    if policy is not None:
        plugins.learner.load_policy(policy)
    if fast is not None:
        fast.begin_run()
    beta = epsilon(episodes, beta_kappa, beta_offset)
    return run_episodes(plugins, fast, np.zeros(episodes), beta, False, streams.test_agents, chunk, progress)
