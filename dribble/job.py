"""One Hydra job: train ``runs`` runs of one configuration, test them (every run, or the best one), write the results.

A job folder holds ``episodes.parquet`` (one row per run, phase and episode), ``policies/`` (one
``.npz`` per run), ``learning_curve.png`` and ``job.json``, written last, which marks the job
complete (or failed, with its error). Trained runs are also kept in the content-addressed
``store`` (when set), so other jobs and later commands (Table 2, replays) reuse them.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from . import __version__
from .config import ConfigError, summarize
from .fingerprint import code_fingerprint
from .measures import CATEGORICAL_MEASURES, best_run_score, episode_measures, final_window, learning_summary
from .schedules import epsilon
from .results import (ResultFileError, atomic_write_bytes, atomic_write_text, file_digest, load_policy, read_json,
                      policy_bytes, save_table, write_json)
from .interfaces import Simulator
from .runner import Plugins, Progress, build, choose_engine, engine_line, plugin_config, run_test_protocol, train

log = logging.getLogger("dribble")
PLUGIN_KINDS = ("simulator", "learner", "q_init", "transfer", "source")
OBJECTIVES = ("table2_row", "fitness")  # objective.name: what a job returns to a sweeper


def method_label(cfg: DictConfig, plugins: Plugins | None = None) -> str:
    """The method's name as the paper writes it ("DL zeros", "NASh optimistic", "Best source"): the
    ``label`` override, else what the job's plugins say of themselves (``Learner.method_label``)."""
    if cfg.get("label"):
        return str(cfg.label)
    return (plugins or build(cfg)).learner.method_label()


def method_identity(cfg: DictConfig, plugins: Plugins) -> dict[str, Any]:
    """What a report keys a job on, never its display text: the plugins' names and the profile
    (``identity``), and what the plugins say of themselves (``label``, ``family``, ``plugins``)."""
    identity = {k: str(cfg[k].name) for k in ("learner", "transfer", "q_init", "source")}
    identity["profile"] = str(cfg.get("profile_name", ""))
    return {"identity": identity, **plugins.learner.describe_method(),
            "simulator": plugins.simulator.describe()}


def plugin_container(cfg: DictConfig) -> dict:
    return {k: OmegaConf.to_container(cfg[k], resolve=True) for k in PLUGIN_KINDS}


def job_entries(cfg: DictConfig) -> list:
    """The registry entries of the plugins a job uses (its five, and ``evaluate.simulator``'s).

    An unknown name is left out: the job's own checks report it.
    """
    from . import registry

    names = [(kind, OmegaConf.select(cfg, f"{kind}.name")) for kind in PLUGIN_KINDS]
    names.append(("simulator", OmegaConf.select(cfg, "evaluate.simulator", default=None)))
    entries = []
    for kind, name in names:
        if isinstance(name, str) and name in registry.names(kind):
            entries.append(registry.get(kind, name))
    return entries


def fingerprint(cfg: DictConfig) -> dict:
    """The code fingerprint of a job (:mod:`dribble.fingerprint`): framework, its plugins, versions."""
    return code_fingerprint(job_entries(cfg))


def run_key(cfg: DictConfig, run: int) -> str:
    """Content address of one trained run: everything that changes its numbers, the code included."""
    blob = json.dumps({"version": __version__, "code": fingerprint(cfg)["digest"], "plugins": plugin_container(cfg),
                       "seed": cfg.seed, "run": run}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


# Keys that change how a job runs or what else it writes, never its numbers: a job done with
# other values of these is still complete (the fast and reference engines agree bit for bit).
NOT_IN_JOB_KEY = ("engine", "chunk", "store", "resume", "figures", "logger", "report")


def job_key(cfg: DictConfig) -> str:
    """Content address of a job's results: its whole config but ``NOT_IN_JOB_KEY``, the version and the
    code fingerprint.

    The excluded keys are dropped before resolving, so ``store``'s ``${hydra:...}`` needs no Hydra.
    """
    kept = OmegaConf.masked_copy(cfg, [k for k in cfg if k not in NOT_IN_JOB_KEY])
    c = OmegaConf.to_container(kept, resolve=True)
    blob = json.dumps({"version": __version__, "code": fingerprint(cfg)["digest"], "policy": given_policy_digest(cfg),
                       **c}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def given_policy_digest(cfg: DictConfig) -> str | None:
    """sha256 of the file ``evaluate.policy`` names: a re-imported policy at the same path is another job."""
    path = (cfg.get("evaluate") or {}).get("policy")
    if not path:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None  # Job refuses a file it cannot read, naming evaluate.policy


def check_top_level(cfg: DictConfig) -> None:
    """The job's own values (everything but the plugins), checked before any plugin is built.

    Hydra's schema (``dribble.schema``) already fixed the types; this refuses keys added with ``+``
    that nothing reads (typos), missing plugin groups and values outside the domains the schema's
    fields declare, each as one :class:`ConfigError` line naming the key, the value and what was expected.
    """
    from . import registry
    from .config import check_declared, lookup, summarize, unknown_key
    from .schema import DribbleConfig, EvaluateConfig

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

    check_declared(DribbleConfig, value)
    # the one check across fields, enabled or not: the window lies within the test episodes
    expected = EvaluateConfig.check_window(value("evaluate.window"), value("evaluate.episodes"))
    if expected is not None:
        raise ConfigError("evaluate.window", value("evaluate.window"), expected)


def physical_memory() -> int:
    """Bytes of memory this process may use: the machine's RAM, or its cgroup's limit if lower."""
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit.isdigit():
            have = min(have, int(limit))
    except OSError:
        pass
    return have


def _size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1000.0
    return ""


def _largest_size(node: Any, prefix: str) -> tuple[str, Any]:
    """The integer leaf with the largest value in a plugin's config: the size to blame for its tables."""
    best: tuple[str, Any] = (prefix, None)
    if dataclasses.is_dataclass(node):
        node = {f.name: getattr(node, f.name) for f in dataclasses.fields(node)}
    if isinstance(node, dict):
        for k, v in node.items():
            key, value = _largest_size(v, f"{prefix}.{k}")
            if value is not None and (best[1] is None or value > best[1]):
                best = (key, value)
    elif isinstance(node, int) and not isinstance(node, bool):
        best = (prefix, node)
    return best


# Bytes per episode row while a job builds its table (about 21 columns, the run's statistics and
# the concatenation's copy); an estimate, used only to refuse sizes that cannot fit.
ROW_BYTES = 400


class Job:
    def __init__(self, cfg: DictConfig, job_dir: Path, job_num: int | None = None):
        self.cfg, self.dir, self.job_num = cfg, Path(job_dir), job_num
        check_top_level(cfg)
        try:
            self.plugins: Plugins = build(cfg)  # every plugin config checked before any work
        except MemoryError as e:
            key, value = _largest_size(OmegaConf.to_container(cfg.learner, resolve=True), "learner")
            raise ConfigError(key, value, f"a size whose tables fit in the {_size(physical_memory())} of memory this "
                                          f"machine has ({summarize(e)})") from None
        self.check_memory()  # before the compiled trainer copies the tables
        self.fast = choose_engine(self.plugins, cfg.engine)
        log.info(engine_line(self.plugins, cfg.engine, self.fast))
        self.method = method_label(cfg, self.plugins)
        self.store = Path(cfg.store) if cfg.store else None
        self.given = None  # evaluate.policy: tables to test instead of training (arrays, header)
        if cfg.evaluate.get("policy"):
            from .importer import load_evaluate_policy

            self.given = load_evaluate_policy(cfg, self.plugins.learner)
        self.trained_on = self.given[1].get("trained_on", cfg.simulator.name) if self.given else cfg.simulator.name
        self.test_sim = self.test_simulator() if cfg.evaluate.enabled else None
        self._test_engines: dict = {}  # the compiled test path of another simulator (evaluate.simulator), once
        if self.store is not None and self.plugins.learner.trains():
            self.check_store()
        self.check_objective()
        from .loggers import make_logger

        t0 = time.perf_counter()
        self.logger = make_logger(cfg, self.dir, self.dir.parent if job_num is not None else None)
        self.logger_seconds = time.perf_counter() - t0

    def _log(self, table: pd.DataFrame, schedule: dict) -> None:
        t0 = time.perf_counter()
        self.logger.log_run(table, schedule)
        self.logger_seconds += time.perf_counter() - t0

    def check_objective(self) -> None:
        """``objective``: what a job returns to a sweeper (Optuna), checked before any episode."""
        obj = self.cfg.get("objective") or {}
        name = obj.get("name")
        if name is None:
            return
        if name not in OBJECTIVES:
            raise ConfigError("objective.name", name, f"null or one of {', '.join(OBJECTIVES)}")
        if name == "table2_row":
            from . import reference

            rows = list(reference.table2()["method"])
            if obj.get("row") not in rows:
                raise ConfigError("objective.row", obj.get("row"), f"a row of Table 2 (one of {', '.join(rows)})")
            if not self.cfg.evaluate.enabled:
                raise ConfigError("evaluate.enabled", False, "true: objective=table2_row scores the test protocol")
        elif not self.plugins.learner.trains():
            raise ConfigError("objective.name", name, "table2_row for a learner that does not train")

    def objective(self, episodes: pd.DataFrame, best: int = 0) -> float | None:
        """The job's score for a sweeper, lower is better (MODEL.md, Measures).

        table2_row: the distance of the best run's test row (episodes evaluate.window) from a row of Table 2,
        |t_DP - t_DP*| / t_DP* + |%t_FS - %t_FS*| / 100 (1 % of time weighs as 1 point of faults);
        fitness: the mean over runs of each run's final-window F."""
        obj = self.cfg.get("objective") or {}
        if obj.get("name") is None:
            return None
        if obj["name"] == "table2_row":
            from . import reference

            lo, hi = self.cfg.evaluate.window
            test = episodes[(episodes["phase"] == "test") & (episodes["run"] == best)
                            & episodes["episode"].between(lo, hi)]
            paper = reference.table2().set_index("method").loc[obj["row"]]
            return float(abs(test["t_dp"].mean() - paper["t_dp_s"]) / paper["t_dp_s"]
                         + abs(test["pct_t_fs"].mean() - paper["pct_t_fs"]) / 100.0)
        train = episodes[episodes["phase"] == "train"]
        first = final_window(int(self.plugins.learner.cfg.episodes))[0]
        return float(train[train["episode"] >= first].groupby("run")["fitness"].mean().mean())

    def check_memory(self) -> None:
        """Refuse sizes whose tables or episode rows cannot fit in this machine's memory, before any episode."""
        cfg, p = self.cfg, self.plugins
        episodes = int(getattr(p.learner.cfg, "episodes", 0)) if p.learner.trains() else 0
        tables = sum(np.asarray(v).nbytes for v in p.learner.policy().values())
        test = int(cfg.evaluate.episodes) if cfg.evaluate.enabled else 0
        if test and cfg.evaluate.runs == "all" and episodes:
            test *= cfg.runs  # every trained run is tested
        rows = cfg.runs * episodes + test
        have = physical_memory()
        need = tables * (cfg.runs + 3) + rows * ROW_BYTES  # an upper bound: the job keeps the best run's tables
        if need <= have:
            return
        one_run = tables * 4 + (rows // cfg.runs) * ROW_BYTES  # what a job of a single run needs
        if one_run <= have:  # one run fits: there are too many of them
            key, value = "runs", cfg.runs
            what = f"{cfg.runs} runs of {rows // cfg.runs} episode rows and tables of {_size(tables)} each"
        elif rows * ROW_BYTES >= tables * (cfg.runs + 3):
            key, value = (("learner.episodes", episodes) if cfg.runs * episodes >= test
                          else ("evaluate.episodes", int(cfg.evaluate.episodes)))
            what = f"{rows} episode rows ({cfg.runs} runs)"
        else:
            key, value = _largest_size(p.learner.cfg, "learner")
            what = f"tables of {_size(tables)} per run ({cfg.runs} runs)"
        raise ConfigError(key, value, f"a size that fits in memory: {what} need about {_size(need)}, this machine "
                                      f"has {_size(have)}")

    def check_store(self) -> None:
        """The store must take this job's runs: found out now, not after the first run trained."""
        try:
            self.store.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(dir=self.store, prefix=".probe.", suffix=".tmp")
            os.close(fd)
            os.unlink(probe)
        except OSError as e:
            raise ConfigError("store", str(self.store), f"a folder this process can write ({e.strerror or e})") from None

    # -- columns shared by every row, so tables of many jobs concatenate without joins --------
    def meta(self) -> dict[str, Any]:
        c = self.cfg
        return {"method": self.method, "experiment": c.experiment_name, "profile": c.profile_name,
                "simulator": c.simulator.name, "learner": c.learner.name, "q_init": c.q_init.name,
                "transfer": c.transfer.name, "source": c.source.name, "seed": int(c.seed),
                "table2_row": c.evaluate.table2_row}

    def table(self, stats: np.ndarray, run: int, phase: str, noise: float, sim=None) -> pd.DataFrame:
        """One run's rows: its episodes' measures after the shared columns (:meth:`meta`)."""
        return self.tables([(stats, run, phase, noise, sim)])

    def tables(self, parts: list[tuple]) -> pd.DataFrame:
        """The rows of several runs ``(stats, run, phase, noise, sim)``, built at once: the same frame
        as the runs' :meth:`table` concatenated, without holding each run's rows twice on the way."""
        columns, measures = [], []
        for stats, run, phase, noise, sim in parts:
            sim = sim or self.plugins.simulator
            measures.append(episode_measures(stats, sim.dt, sim.report_speedup, self.cfg.fitness.t_dp_max))
            columns.append({**self.meta(), "simulator": sim.plugin_name, "trained_on": self.trained_on,
                            "run": run, "phase": phase, "noise": noise})
        df = pd.concat(measures, ignore_index=True) if len(measures) > 1 else measures[0]
        lengths = [len(m) for m in measures]
        del measures
        for k in reversed(list(columns[0])):
            values = [c[k] for c in columns]
            if all(isinstance(v, str) for v in values):  # a byte a row, not a string (written as text: text_columns)
                categories = list(dict.fromkeys(values))
                codes = np.repeat(np.array([categories.index(v) for v in values], dtype=np.int32), lengths)
                df.insert(0, k, pd.Categorical.from_codes(codes, categories))
            elif all(v == values[0] and type(v) is type(values[0]) for v in values):
                df.insert(0, k, values[0])
            else:  # as a scalar column of each run's own frame would be, then concatenated
                df.insert(0, k, pd.concat([pd.Series(v, index=range(n)) for v, n in zip(values, lengths)],
                                          ignore_index=True))
        return df

    @staticmethod
    def text_columns(df: pd.DataFrame) -> tuple[str, ...]:
        """The shared columns :meth:`tables` holds as categories, which the job's file has as text."""
        return tuple(c for c in df.columns
                     if c not in CATEGORICAL_MEASURES and isinstance(df[c].dtype, pd.CategoricalDtype))

    # -- training --------------------------------------------------------------------------
    def train_run(self, run: int) -> np.ndarray:
        """Statistics of one trained run; the learner holds its tables afterwards."""
        p, cfg = self.plugins, self.cfg
        key = run_key(cfg, run)
        cached = self._cached_run(key, run)
        if cached is not None:
            return cached
        if self.store is not None and cfg.resume:
            log.info("%s run %d: training (the store has no run of this config and code, key %s)", self.method,
                     run, key)
        progress = Progress(f"{self.method} run {run} ({run_span(cfg.runs)})", p.learner.cfg.episodes)
        t0 = time.perf_counter()
        stats = train(p, self.fast, cfg.seed, run, cfg.chunk, progress=progress)
        seconds = time.perf_counter() - t0
        meta = {"config": plugin_container(cfg), "seed": int(cfg.seed), "run": run, "method": self.method,
                "key": key, "fingerprint": fingerprint(cfg), "seconds": seconds, "steps": int(stats[:, 0].sum())}
        data = policy_bytes({**p.learner.policy(), "train_stats": stats}, meta)
        self._save_policy(self.dir / "policies" / f"run_{run}.npz", data)
        if self.store is not None:
            self._save_policy(self.store / key / f"run_{run}.npz", data)
        return stats

    def _save_policy(self, path: Path, data: bytes) -> None:
        atomic_write_bytes(path, data)
        atomic_write_text(path.with_suffix(".yaml"), self.config_yaml)  # the config beside it

    @functools.cached_property
    def config_yaml(self) -> str:
        """The job's config as YAML (written beside every policy; rendered once, it costs ~30 ms)."""
        return OmegaConf.to_yaml(self.cfg)

    def _foreign(self, meta: dict, key: str, run: int) -> str | None:
        """Why a stored run's own header does not belong to the slot it was found in (None: it does)."""
        code = fingerprint(self.cfg)["digest"]
        found = (meta.get("fingerprint") or {}).get("digest") if isinstance(meta.get("fingerprint"), dict) else None
        if meta.get("key") != key:
            return f"its header names key {meta.get('key')!r}, not {key!r}"
        if found != code:
            return f"it was trained by other code (fingerprint {found}, now {code})"
        expected = json.loads(json.dumps(plugin_container(self.cfg), sort_keys=True))
        if meta.get("config") != expected:
            where, stored, wanted = first_difference(meta.get("config"), expected)
            return f"it was trained with {where}={stored!r}, not {wanted!r}"
        if meta.get("seed") != int(self.cfg.seed) or meta.get("run") != run:
            return f"it is run {meta.get('run')!r} of seed {meta.get('seed')!r}, not run {run} of seed {self.cfg.seed}"
        return None

    def _cached_run(self, key: str, run: int) -> np.ndarray | None:
        if self.store is None or not self.cfg.resume:
            return None
        path = self.store / key / f"run_{run}.npz"
        if not path.exists():
            return None
        try:
            arrays, meta = load_policy(path)
        except ResultFileError as e:
            log.warning("ignoring a stored run that cannot be read: %s; retraining it", e)
            return None
        foreign = self._foreign(meta, key, run)
        if foreign is None and "train_stats" not in arrays:
            foreign = "it holds no training statistics"
        if foreign is not None:
            log.warning("ignoring the stored run %s: %s; retraining it", path, foreign)
            return None
        try:
            self.plugins.learner.load_policy(arrays)
        except (ValueError, KeyError) as e:
            log.warning("ignoring the stored run %s: %s; retraining it", path, summarize(e))
            return None
        target = self.dir / "policies" / f"run_{run}.npz"
        atomic_write_bytes(target, path.read_bytes())
        atomic_write_text(target.with_suffix(".yaml"), self.config_yaml)
        log.info("%s run %d (%s): reusing the stored run %s", self.method, run, run_span(self.cfg.runs), path)
        return arrays["train_stats"]

    # -- the test protocol -----------------------------------------------------------------
    def test_simulator(self) -> Simulator:
        """The simulator of the test protocol: the job's own, or ``evaluate.simulator`` (built with the job,
        so that its config is checked before any episode). The other simulator takes the job's values of
        the fields both configs have (the task: rewards, termination, walk engine, ...) and its own defaults
        for the rest (how its ball moves)."""
        name = self.cfg.evaluate.simulator
        if not name or name == self.cfg.simulator.name:
            return self.plugins.simulator
        from . import registry

        fields = {f.name for f in dataclasses.fields(registry.get("simulator", name).config_cls)} - {"name"}
        own = OmegaConf.to_container(self.cfg.simulator, resolve=True)
        shared = {k: v for k, v in own.items() if k in fields}
        entry, sim_cfg = plugin_config("simulator", {"name": name, **shared})
        return entry.cls(sim_cfg)

    def test(self, run: int, policy: dict[str, np.ndarray] | None, sim: Simulator | None = None) -> np.ndarray:
        """The paper's test protocol: frozen greedy tables, beta decaying over the test episodes."""
        ev = self.cfg.evaluate
        sim = sim or self.plugins.simulator
        p = dataclasses.replace(self.plugins, simulator=sim)
        if sim is self.plugins.simulator:
            fast = self.fast
        else:  # built once for the job's tests on this simulator
            if id(sim) not in self._test_engines:  # (the simulator is kept with it, so its id stays its own)
                self._test_engines[id(sim)] = (sim, choose_engine(p, self.cfg.engine))
            fast = self._test_engines[id(sim)][1]
        progress = Progress(f"{self.method} test of run {run} on {sim.plugin_name}", ev.episodes)
        return run_test_protocol(p, fast, self.cfg.seed, run, policy, ev.episodes, ev.noise, ev.beta_kappa,
                             ev.beta_offset, self.cfg.chunk, progress)

    def _test_part(self, run: int, policy: dict[str, np.ndarray] | None) -> tuple:
        """The test protocol on run ``run``'s tables (its own test streams), logged; its raw part."""
        ev, sim = self.cfg.evaluate, self.test_sim
        part = (self.test(run, policy, sim), run, "test", ev.noise, sim)
        self._log(self.table(*part), {"beta": epsilon(ev.episodes, ev.beta_kappa, ev.beta_offset)})
        return part

    def run(self) -> dict[str, Any]:
        cfg, p = self.cfg, self.plugins
        t0 = time.perf_counter()
        clear_results(self.dir)  # nothing of an earlier, killed or different run may mix with this one
        train_noise = p.simulator.noise
        ev = cfg.evaluate
        test_all = bool(ev.enabled) and ev.runs == "all"  # evaluate.runs: every trained run, or the best one
        parts, tests, scores = [], [], {}  # the runs' raw statistics; their rows are built once, at the end
        best_policy, best_so_far = None, 0  # only the best run's tables so far are kept (policies/ has every run's)
        if self.given is not None:  # no training: the test protocol runs on the given tables, as run 0
            best_policy = self.given[0]
        elif p.learner.trains():
            for run in range(cfg.runs):
                p.simulator.noise = train_noise
                stats = self.train_run(run)
                df = self.table(stats, run, "train", train_noise)
                parts.append((stats, run, "train", train_noise, None))
                lc = p.learner.cfg
                self._log(df, {"eps": epsilon(lc.episodes, lc.eps_kappa, lc.eps_offset)})
                scores[run] = best_run_score(df, p.learner.cfg.episodes)
                del df
                if test_all:  # tested now, while the learner holds this run's tables: one run's tables at a time
                    tests.append(self._test_part(run, {k: np.array(v) for k, v in p.learner.policy().items()}))
                elif best_policy is None or scores[run] > scores[best_so_far]:  # max()'s rule: the first best
                    best_so_far, best_policy = run, {k: np.array(v) for k, v in p.learner.policy().items()}
        best = max(scores, key=scores.get) if scores else 0
        if ev.enabled and not tests:  # evaluate.runs=best, a given policy, or a learner that does not train
            tests.append(self._test_part(best, best_policy))
        tested = [run for _, run, *_ in tests]
        parts += tests  # every training row first, in run order, then the tests in run order
        del tests
        episodes = self.tables(parts) if parts else pd.DataFrame()
        del parts
        learning = None
        if scores:  # from the training rows' few columns it reads
            learning = learning_summary(episodes.loc[episodes["phase"] == "train", LEARNING_COLUMNS],
                                        p.learner.cfg.episodes)
            log.info("%s learning over %d runs: %s", self.method, cfg.runs, describe_learning(learning))
        key = job_key(cfg)
        save_table(self.dir / "episodes.parquet", episodes, {"config": OmegaConf.to_container(cfg, resolve=True),
                                                             "key": key, "job": self.job_num},
                   text=self.text_columns(episodes))
        # the trained runs' policies (a given evaluate.policy stays where it is; its sha256 is in the key)
        written = ["episodes.parquet", *(f"policies/run_{r}.{ext}" for r in scores for ext in ("npz", "yaml"))]
        rows, steps = len(episodes), int(episodes["steps"].sum()) if len(episodes) else 0
        objective, final = self.objective(episodes, best), _final_values(episodes, p.learner.cfg)
        test_row = test_result(episodes, best, ev.window) if ev.enabled else None
        if test_row is not None:
            log.info("%s %s", self.method, describe_test(test_row))
        curve = episodes[CURVE_COLUMNS] if cfg.figures and len(episodes) else None
        del episodes  # the figure reads a few columns: the full rows are not held while it is drawn
        if curve is not None:
            from .figures import Look, learning_curve

            look = Look(smoother=cfg.report.smoother, span=cfg.report.span, window=cfg.fitness.smooth, band=cfg.report.band)
            learning_curve(curve, self.dir / "learning_curve.png", title=self.method, look=look)
            if (self.dir / "learning_curve.png").exists():  # not drawn for a job without training rows
                written.append("learning_curve.png")
            del curve
        record = {"status": "ok", "method": self.method, "method_identity": method_identity(cfg, p), "key": key,
                  "job": self.job_num,
                  "fingerprint": fingerprint(cfg), "files": {f: file_digest(self.dir / f) for f in written},
                  "best_run": best, "tested_runs": tested,
                  "scores": scores, "learning": learning, "seconds": time.perf_counter() - t0, "rows": rows,
                  "steps": steps,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "objective": objective, "test": test_row}
        t_log = time.perf_counter()
        self.logger.finish({**record, "final": final}, [self.dir / f for f in written])
        record["logger_seconds"] = self.logger_seconds + time.perf_counter() - t_log  # what tracking cost
        write_json(self.dir / "job.json", record)
        return record


LEARNING_COLUMNS = ["run", "episode", "t_dp", "pct_t_fs", "termination"]  # what learning_summary reads
CURVE_COLUMNS = ["method", "run", "phase", "episode", "t_dp", "pct_t_fs"]  # what the job's learning curve reads


def run_span(runs: int) -> str:
    """"runs 0..4": runs are numbered from 0 everywhere (logs, files ``run_R``, the ``run`` column, ``best_run``)."""
    return f"runs 0..{runs - 1}"


def test_result(episodes: pd.DataFrame, run: int, window) -> dict | None:
    """The test protocol's result of ``run`` (the best one, or a given policy's run 0): t_DP and %t_FS,
    mean and SD (ddof = 1) over test episodes window[0]..window[1], as a row of Table 2."""
    lo, hi = (int(w) for w in window)
    rows = episodes[(episodes["phase"] == "test") & (episodes["run"] == run) & episodes["episode"].between(lo, hi)]
    if rows.empty:
        return None
    sd = (lambda c: float(rows[c].std(ddof=1)) if len(rows) > 1 else 0.0)
    return {"run": int(run), "window": [lo, hi], "episodes": int(len(rows)),
            "t_dp": float(rows["t_dp"].mean()), "t_dp_sd": sd("t_dp"),
            "pct_t_fs": float(rows["pct_t_fs"].mean()), "pct_t_fs_sd": sd("pct_t_fs")}


def describe_test(t: dict) -> str:
    """"test of run 3: t_DP 47.21 ± 2.05 s, %t_FS 1.20 ± 3.01 (mean ± SD over test episodes 70..100, 31 episodes)"."""
    return (f"test of run {t['run']}: t_DP {t['t_dp']:.2f} ± {t['t_dp_sd']:.2f} s, %t_FS {t['pct_t_fs']:.2f} ± "
            f"{t['pct_t_fs_sd']:.2f} (mean ± SD over test episodes {t['window'][0]}..{t['window'][1]}, "
            f"{t['episodes']} episodes)")


def _final_values(episodes: pd.DataFrame, learner_cfg) -> dict[str, float]:
    """Final-window means of the training measures (a tracker's summary of the job)."""
    measures = ["t_dp", "pct_t_fs", "fitness"]
    if not len(episodes):
        return {}
    late = (episodes["phase"] == "train") & (episodes["episode"] >= final_window(int(learner_cfg.episodes))[0])
    if not late.any():
        return {}
    rows = episodes.loc[late, measures]  # the rows' measures alone
    return {m: float(rows[m].mean()) for m in measures}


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


def first_difference(a: Any, b: Any, prefix: str = "") -> tuple[str, Any, Any]:
    """The first dotted key where two nested configs differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if a.get(k, "<missing>") != b.get(k, "<missing>"):
                return first_difference(a.get(k, "<missing>"), b.get(k, "<missing>"), f"{prefix}.{k}" if prefix else str(k))
    return prefix or "config", a, b


def check_complete(cfg: DictConfig, job_dir: Path) -> tuple[dict | None, str]:
    """``(record, "")`` for a complete earlier run of this very job in this folder, else ``(None, why)``
    (``why`` is empty when there is no record at all).

    Complete means: ``job.json`` (written last, atomically, and removed first when a job starts)
    says ``ok``; was written by the same code (its fingerprint) for the same results
    (:func:`job_key`, so a failed run's record or one of another config never counts); and every
    file it vouches for is there with the size and sha256 it recorded.
    """
    d = Path(job_dir)
    if not cfg.resume:
        return None, ""
    path = d / "job.json"
    if not path.exists():
        return None, ""
    try:
        record = read_json(path)
    except (OSError, ValueError) as e:
        return None, f"{path} cannot be read ({summarize(e)})"
    if not isinstance(record, dict):
        return None, f"{path} is not a job record"
    if record.get("status") != "ok":
        return None, "its earlier run did not finish ok"
    code = fingerprint(cfg)["digest"]
    found = record.get("fingerprint", {}).get("digest") if isinstance(record.get("fingerprint"), dict) else None
    if found != code:
        return None, f"its results were made by other code (fingerprint {found}, now {code})"
    if record.get("key") != job_key(cfg):
        return None, "its config differs from this job's"
    files = record.get("files")
    if not isinstance(files, dict) or "episodes.parquet" not in files:
        return None, f"{path} lists no files to verify"
    for name, expected in sorted(files.items()):
        try:
            actual = file_digest(d / name)
        except OSError:
            return None, f"{d / name} is missing"
        if actual != expected:
            return None, (f"{d / name} is not the file job.json recorded ({actual['bytes']} bytes, sha256 "
                          f"{actual['sha256'][:12]}..., recorded {expected.get('bytes') if isinstance(expected, dict) else expected})")
    return record, ""


def completed(cfg: DictConfig, job_dir: Path) -> dict | None:
    """The record of a complete earlier run of this very job in this folder, if any (:func:`check_complete`)."""
    return check_complete(cfg, job_dir)[0]
