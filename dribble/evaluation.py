"""A job's test protocol (``evaluate.*``): frozen greedy tables on a simulator built for it.

The simulator is built from the config at ``evaluate.noise`` (NOISE is config: a built simulator is
never changed), as the job's own or as ``evaluate.simulator``, before any episode, so its config and
its engine are checked with the job's.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from omegaconf import DictConfig, OmegaConf

from . import registry
from .config import ConfigError
from .interfaces import Simulator
from .runner import Plugins, Progress, choose_engine, plugin_config, run_test_protocol
from .schedules import epsilon


def test_simulator(cfg: DictConfig) -> Simulator:
    """The test protocol's simulator at ``evaluate.noise``: the job's own, or ``evaluate.simulator``, which
    takes the job's values of the fields both configs have (the task: rewards, termination, walk engine,
    ...) and its own defaults for the rest (how its ball moves)."""
    name = cfg.evaluate.simulator or cfg.simulator.name
    fields = {f.name for f in dataclasses.fields(registry.get("simulator", name).config_cls)} - {"name"}
    if "noise" not in fields:
        raise ConfigError("evaluate.noise", cfg.evaluate.noise, f"a simulator whose config has a noise field "
                                                                f"(simulator {name!r} has none)")
    own = OmegaConf.to_container(cfg.simulator, resolve=True)
    shared = {k: v for k, v in own.items() if k in fields}
    entry, sim_cfg = plugin_config("simulator", {**shared, "name": name, "noise": cfg.evaluate.noise})
    return entry.cls(sim_cfg)


class Evaluation:
    """The test protocol of one job: its simulator, its engine, and its runs (each on its own streams)."""

    def __init__(self, cfg: DictConfig, plugins: Plugins, method: str):
        self.cfg, self.method = cfg, method
        self.simulator = test_simulator(cfg)
        self.plugins = dataclasses.replace(plugins, simulator=self.simulator)  # the job's learner, tested
        self.fast = choose_engine(self.plugins, cfg.engine)

    def schedule(self) -> dict[str, np.ndarray]:
        ev = self.cfg.evaluate
        return {"beta": epsilon(ev.episodes, ev.beta_kappa, ev.beta_offset)}

    def run(self, run: int, policy: dict[str, np.ndarray] | None) -> np.ndarray:
        """The paper's test protocol on run ``run``'s tables: frozen greedy, beta decaying over the episodes."""
        ev = self.cfg.evaluate
        progress = Progress(f"{self.method} test of run {run} on {self.simulator.plugin_name}", ev.episodes)
        return run_test_protocol(self.plugins, self.fast, self.cfg.seed, run, policy, ev.episodes, ev.beta_kappa,
                                 ev.beta_offset, self.cfg.chunk, progress)
