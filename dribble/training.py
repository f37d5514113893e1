"""A job's runs: each trained from its own streams, or taken from the store when it holds the very run."""
from __future__ import annotations

import functools
import logging
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from . import runner
from .identity import plugin_container
from .replicates import job_runs
from .results import policy_bytes
from .runner import Plugins, Progress
from .store import RunStore, fingerprint, run_key, save_policy_file

log = logging.getLogger("dribble")


def run_span(runs: range) -> str:
    """"runs 0..4": runs are numbered from 0 everywhere (logs, files ``run_R``, the ``run`` column, ``best_run``)."""
    return f"runs {runs.start}..{runs.stop - 1}"


class Training:
    """Trains a job's runs into ``policies/`` (and the store), or copies them from the store."""

    def __init__(self, cfg: DictConfig, plugins: Plugins, fast, method: str, job_dir: Path):
        self.cfg, self.plugins, self.fast, self.method = cfg, plugins, fast, method
        self.policies = Path(job_dir) / "policies"
        self.store = RunStore(Path(cfg.store), cfg) if cfg.store else None
        if self.store is not None and plugins.learner.trains():
            self.store.check_writable()

    def run(self, run: int) -> np.ndarray:
        """Statistics of one trained run; the learner holds its tables afterwards."""
        cfg, key = self.cfg, run_key(self.cfg, run)
        stored = self.store.lookup(key, run, self.plugins.learner) if self.store is not None and cfg.resume else None
        if stored is not None:
            path, stats = stored
            save_policy_file(self.policies / f"run_{run}.npz", path.read_bytes(), self.config_yaml)
            log.info("%s run %d (%s): reusing the stored run %s", self.method, run, run_span(job_runs(cfg)), path)
            return stats
        if self.store is not None and cfg.resume:
            log.info("%s run %d: training (%s)", self.method, run, self.store.why_missing(key, run))
        progress = Progress(f"{self.method} run {run} ({run_span(job_runs(cfg))})", self.plugins.learner.cfg.episodes)
        t0 = time.perf_counter()
        stats = runner.train(self.plugins, self.fast, cfg.seed, run, cfg.chunk, progress=progress)
        meta = {"config": plugin_container(cfg), "seed": int(cfg.seed), "run": run, "method": self.method,
                "key": key, "fingerprint": fingerprint(cfg), "seconds": time.perf_counter() - t0,
                "steps": int(stats[:, 0].sum())}
        data = policy_bytes({**self.plugins.learner.policy(), "train_stats": stats}, meta)
        save_policy_file(self.policies / f"run_{run}.npz", data, self.config_yaml)
        if self.store is not None:
            self.store.save(key, run, data, self.config_yaml)
        return stats

    @functools.cached_property
    def config_yaml(self) -> str:
        """The job's config as YAML (written beside every policy; rendered once, it costs ~30 ms)."""
        return OmegaConf.to_yaml(self.cfg)
