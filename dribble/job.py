"""One Hydra job: train ``runs`` runs of one configuration, test the best one, write the results.

A job folder holds ``episodes.parquet`` (one row per run, phase and episode), ``policies/`` (one
``.npz`` per run), ``learning_curve.png`` and ``job.json``, written last, which marks the job
complete (or failed, with its error). Trained runs are also kept in the content-addressed
``store`` (when set), so other jobs and later commands (Table 2, replays) reuse them.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import resource
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from . import __version__
from .config import ConfigError
from .measures import best_run_score, episode_measures, learning_summary
from .results import ResultFileError, load_policy, read_json, save_policy, save_table, write_json
from .interfaces import Simulator
from .runner import Plugins, Progress, build, choose_engine, plugin_config, run_test_protocol, train

log = logging.getLogger("dribble")
PLUGIN_KINDS = ("simulator", "learner", "q_init", "transfer", "source")
TABLE2_ROWS = ("test", "learning")  # evaluate.table2_row: how a method's per-row Table 2 row is computed


def method_label(cfg: DictConfig) -> str:
    """The method's name as the paper writes it: "DL zeros", "NASh optimistic", "Best source"."""
    if cfg.get("label"):
        return str(cfg.label)
    learner, transfer, q, src = cfg.learner.name, cfg.transfer.name, cfg.q_init.name, cfg.source.name
    if learner == "source_only":
        return f"{src.capitalize()} source"
    if learner == "rl_flc":
        return "RL-FLC"
    base = {"none": "DL", "cosh": "CoSh", "nash": "NASh"}.get(transfer, transfer)
    if learner == "centralized":
        base = "Centralized" if transfer == "none" else f"Centralized {base}"
    elif learner != "decentralized":
        base = f"{learner} {base}"
    label = f"{base} {q}"
    if transfer != "none" and src != "best":
        label += f" ({src} source)"
    return label


def plugin_container(cfg: DictConfig) -> dict:
    return {k: OmegaConf.to_container(cfg[k], resolve=True) for k in PLUGIN_KINDS}


def run_key(cfg: DictConfig, run: int) -> str:
    """Content address of one trained run: everything that changes its numbers."""
    blob = json.dumps({"version": __version__, "plugins": plugin_container(cfg), "seed": cfg.seed, "run": run},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


# Keys that change how a job runs or what else it writes, never its numbers: a job done with
# other values of these is still complete (the fast and reference engines agree bit for bit).
NOT_IN_JOB_KEY = ("engine", "chunk", "store", "resume", "figures")


def job_key(cfg: DictConfig) -> str:
    """Content address of a job's results: its whole config but ``NOT_IN_JOB_KEY``, and the version.

    The excluded keys are dropped before resolving, so ``store``'s ``${hydra:...}`` needs no Hydra.
    """
    kept = OmegaConf.masked_copy(cfg, [k for k in cfg if k not in NOT_IN_JOB_KEY])
    c = OmegaConf.to_container(kept, resolve=True)
    return hashlib.sha256(json.dumps({"version": __version__, **c}, sort_keys=True, default=str).encode()).hexdigest()[:20]


def check_top_level(cfg: DictConfig) -> None:
    """The job's own values (everything but the plugins), checked before any plugin is built.

    Hydra's schema (``dribble.schema``) already fixed the types; this refuses keys added with ``+``
    that nothing reads (typos), missing plugin groups and values outside their domain, each as one
    :class:`ConfigError` line.
    """
    from . import registry
    from .config import (finite, length, lookup, nonneg, nonneg_int, one_of, positive, positive_int, summarize,
                         unknown_key)
    from .runner import ENGINES
    from .schema import DribbleConfig

    for key in cfg:
        expected = unknown_key(DribbleConfig, str(key))
        if expected is not None and key != "hydra":
            raise ConfigError(str(key), OmegaConf.select(cfg, str(key), throw_on_resolution_failure=False), expected)
    for kind in PLUGIN_KINDS:
        if not isinstance(cfg.get(kind), DictConfig):
            raise ConfigError(kind, cfg.get(kind), f"a {kind} (one of {', '.join(registry.names(kind))})")

    def value(key: str):
        try:
            v = OmegaConf.select(cfg, key)
            return OmegaConf.to_container(v, resolve=True) if OmegaConf.is_list(v) else v
        except Exception as e:  # an interpolation that does not resolve
            raise ConfigError(key, lookup(OmegaConf.to_container(cfg), key),
                              f"an interpolation that resolves ({summarize(e)})") from e

    def finite_list(v):
        return None if isinstance(v, list) and all(finite(x) is None for x in v) else "a list of finite numbers"

    def window(v):
        episodes = value("evaluate.episodes")
        return length(2, positive_int)(v) or (
            None if v[0] <= v[1] <= episodes else f"[first, last] with 1 <= first <= last <= {episodes}")

    checks = [("runs", positive_int), ("chunk", positive_int), ("seed", nonneg_int), ("engine", one_of(*ENGINES)),
              ("fitness.t_dp_max", positive), ("fitness.smooth", positive_int), ("fitness.thresholds", finite_list),
              ("evaluate.table2_row", one_of(*TABLE2_ROWS))]
    if value("evaluate.enabled"):
        checks += [("evaluate.episodes", positive_int), ("evaluate.noise", nonneg), ("evaluate.beta_kappa", nonneg),
                   ("evaluate.window", window)]
    for key, check in checks:
        v = value(key)
        expected = check(v)
        if expected is not None:
            raise ConfigError(key, v, expected)


class Job:
    def __init__(self, cfg: DictConfig, job_dir: Path):
        self.cfg, self.dir = cfg, Path(job_dir)
        check_top_level(cfg)
        self.plugins: Plugins = build(cfg)  # every plugin config checked before any work
        self.fast = choose_engine(self.plugins, cfg.engine)
        self.method = method_label(cfg)
        self.store = Path(cfg.store) if cfg.store else None
        self.given = None  # evaluate.policy: tables to test instead of training (arrays, header)
        if cfg.evaluate.get("policy"):
            from .importer import load_evaluate_policy

            self.given = load_evaluate_policy(cfg, self.plugins.learner)
        self.trained_on = self.given[1].get("trained_on", cfg.simulator.name) if self.given else cfg.simulator.name

    # -- columns shared by every row, so tables of many jobs concatenate without joins --------
    def meta(self) -> dict[str, Any]:
        c = self.cfg
        return {"method": self.method, "experiment": c.experiment_name, "profile": c.profile_name,
                "simulator": c.simulator.name, "learner": c.learner.name, "q_init": c.q_init.name,
                "transfer": c.transfer.name, "source": c.source.name, "seed": int(c.seed),
                "table2_row": c.evaluate.table2_row}

    def table(self, stats: np.ndarray, run: int, phase: str, noise: float, sim=None) -> pd.DataFrame:
        sim = sim or self.plugins.simulator
        df = episode_measures(stats, sim.dt, sim.report_speedup, self.cfg.fitness.t_dp_max)
        cols = {**self.meta(), "simulator": sim.plugin_name, "trained_on": self.trained_on,
                "run": run, "phase": phase, "noise": noise}
        for k, v in reversed(list(cols.items())):
            df.insert(0, k, v)
        return df

    # -- training --------------------------------------------------------------------------
    def train_run(self, run: int) -> np.ndarray:
        """Statistics of one trained run; the learner holds its tables afterwards."""
        p, cfg = self.plugins, self.cfg
        key = run_key(cfg, run)
        cached = self._cached_run(key, run)
        if cached is not None:
            return cached
        progress = Progress(f"{self.method} run {run + 1}/{cfg.runs}", p.learner.cfg.episodes)
        t0 = time.perf_counter()
        stats = train(p, self.fast, cfg.seed, run, cfg.chunk, progress=progress)
        seconds = time.perf_counter() - t0
        meta = {"config": plugin_container(cfg), "seed": int(cfg.seed), "run": run, "method": self.method,
                "key": key, "seconds": seconds, "steps": int(stats[:, 0].sum())}
        arrays = {**p.learner.policy(), "train_stats": stats}
        self._save_policy(self.dir / "policies" / f"run_{run}.npz", arrays, meta)
        if self.store is not None:
            self._save_policy(self.store / key / f"run_{run}.npz", arrays, meta)
        return stats

    def _save_policy(self, path: Path, arrays, meta) -> None:
        save_policy(path, arrays, meta)
        OmegaConf.save(self.cfg, path.with_suffix(".yaml"))  # the config beside it

    def _cached_run(self, key: str, run: int) -> np.ndarray | None:
        if self.store is None or not self.cfg.resume:
            return None
        path = self.store / key / f"run_{run}.npz"
        if not path.exists():
            return None
        try:
            arrays, meta = load_policy(path)
        except ResultFileError as e:
            log.warning("ignoring a stored run that cannot be read: %s", e)
            return None
        self.plugins.learner.load_policy(arrays)
        target = self.dir / "policies" / f"run_{run}.npz"
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
        OmegaConf.save(self.cfg, target.with_suffix(".yaml"))
        log.info("%s run %d/%d: reusing the stored run %s", self.method, run + 1, self.cfg.runs, path)
        return arrays["train_stats"]

    # -- the test protocol -----------------------------------------------------------------
    def test_simulator(self) -> Simulator:
        """The simulator of the test protocol: the job's own, or ``evaluate.simulator`` with its defaults."""
        name = self.cfg.evaluate.simulator
        if not name or name == self.cfg.simulator.name:
            return self.plugins.simulator
        entry, sim_cfg = plugin_config("simulator", {"name": name})
        return entry.cls(sim_cfg)

    def test(self, run: int, policy: dict[str, np.ndarray] | None, sim: Simulator | None = None) -> np.ndarray:
        """The paper's test protocol: frozen greedy tables, beta decaying over the test episodes."""
        ev = self.cfg.evaluate
        sim = sim or self.plugins.simulator
        p = dataclasses.replace(self.plugins, simulator=sim)
        fast = self.fast if sim is self.plugins.simulator else choose_engine(p, self.cfg.engine)
        progress = Progress(f"{self.method} test of run {run + 1} on {sim.plugin_name}", ev.episodes)
        return run_test_protocol(p, fast, self.cfg.seed, run, policy, ev.episodes, ev.noise, ev.beta_kappa,
                             ev.beta_offset, self.cfg.chunk, progress)

    def run(self) -> dict[str, Any]:
        cfg, p = self.cfg, self.plugins
        t0 = time.perf_counter()
        clear_results(self.dir)  # nothing of an earlier, killed or different run may mix with this one
        train_noise = p.simulator.noise
        tables, policies, scores = [], {}, {}
        if self.given is not None:  # no training: the test protocol runs on the given tables, as run 0
            policies[0] = self.given[0]
        elif p.learner.trains():
            for run in range(cfg.runs):
                p.simulator.noise = train_noise
                stats = self.train_run(run)
                df = self.table(stats, run, "train", train_noise)
                tables.append(df)
                policies[run] = {k: np.array(v) for k, v in p.learner.policy().items()}
                scores[run] = best_run_score(df, p.learner.cfg.episodes)
        best = max(scores, key=scores.get) if scores else 0
        learning = learning_summary(pd.concat(tables), p.learner.cfg.episodes) if tables else None
        if learning:
            log.info("%s learning over %d runs: %s", self.method, cfg.runs, describe_learning(learning))
        if cfg.evaluate.enabled:
            sim = self.test_simulator()
            stats = self.test(best, policies.get(best), sim)
            tables.append(self.table(stats, best, "test", cfg.evaluate.noise, sim))
        episodes = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
        save_table(self.dir / "episodes.parquet", episodes, {"config": OmegaConf.to_container(cfg, resolve=True)})
        if cfg.figures and len(episodes):
            from .figures import learning_curve

            learning_curve(episodes, self.dir / "learning_curve.png", title=self.method)
        record = {"status": "ok", "method": self.method, "key": job_key(cfg), "best_run": best,
                  "scores": scores, "learning": learning, "seconds": time.perf_counter() - t0, "rows": len(episodes),
                  "steps": int(episodes["steps"].sum()) if len(episodes) else 0,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
        write_json(self.dir / "job.json", record)
        return record


def describe_learning(learning: dict) -> str:
    """One line: early against late episodes (t_DP, %t_FS, share of episodes reaching the goal)."""
    return "; ".join(
        f"episodes {w['first']}-{w['last']}: t_DP {w['t_dp']:.1f} s, %t_FS {w['pct_t_fs']:.1f}, "
        f"goal {100 * w['goal']:.0f} % (runs {100 * w['goal_runs_min']:.0f}-{100 * w['goal_runs_max']:.0f} %)"
        for w in learning.values())


RESULT_FILES = ("job.json", "episodes.parquet", "learning_curve.png")


def clear_results(job_dir: Path) -> None:
    """Remove a job's result files, ``job.json`` first, and the temp files of a killed write.

    Hydra's own files (``.hydra/``, the job's log) stay. Since the marker goes first, a kill
    during the clean-up still leaves a folder that reads as incomplete.
    """
    d = Path(job_dir)
    for name in RESULT_FILES:
        (d / name).unlink(missing_ok=True)
    shutil.rmtree(d / "policies", ignore_errors=True)
    for tmp in d.glob(".*.tmp"):  # results.atomic_write_bytes's names
        tmp.unlink(missing_ok=True)


def completed(cfg: DictConfig, job_dir: Path) -> dict | None:
    """The record of a complete earlier run of this very job in this folder, if any.

    Complete means: ``job.json`` (written last, atomically, and removed first when a job starts)
    says ``ok``, was written for the same results (:func:`job_key`, so a failed run's record or
    one of another config never counts), and the files it vouches for are still there.
    """
    d = Path(job_dir)
    if not cfg.resume:
        return None
    try:
        record = read_json(d / "job.json")
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("status") != "ok" or record.get("key") != job_key(cfg):
        return None
    files = [d / "episodes.parquet", *(d / "policies" / f"run_{run}.npz" for run in record.get("scores", {}))]
    if not all(f.exists() for f in files):
        return None
    return record
