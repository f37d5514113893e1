"""Experiment trackers for a job's per-episode results: ``logger=none`` (the tables alone, the default),
``logger=csv`` (also the job's table as text, ``JOB_DIR/episodes.csv``), ``logger=tensorboard``,
``logger=mlflow`` and ``logger=wandb``.

A logger is handed each run's per-episode table once the run is done (and the test protocol's
once it is done), never a step: the compiled episodes run exactly as without it. Writers:

- tensorboard: tensorboardX event files (no torch), one run folder per replicate under
  ``JOB_DIR/tensorboard`` (``METHOD__seedS__runR``): scalars ``PHASE/MEASURE`` per episode (the episode
  is the step), eps and beta of the schedules, and the flattened config as hparams;
- mlflow: through MLflow's client (:mod:`dribble.mlflow_tracking`), by default into a SQLite file in the
  sweep's (a single job's) folder: one MLflow run per job (its flattened config as params, the per-episode
  measures averaged over its runs and those of its test as metrics ``train/MEASURE``, ``test/MEASURE``,
  the job's tables and figures as artifacts), nested under one run of the sweep; logged by the
  collection in a sweep, by the job itself in a single run;
- wandb: through W&B's client, one W&B run per replicate (``METHOD__seedS__runR``) under ``JOB_DIR/wandb``,
  grouped by configuration (``group``; ``job_type`` train, or test), the flattened config as its config,
  ``PHASE/MEASURE`` per episode against ``episode``, the job's tables and figures as an artifact; logged by
  the job when it is done. Offline unless ``logger.mode`` or ``WANDB_MODE`` says otherwise or the user has
  logged in (:func:`wandb_mode`).

Whichever tracker, a redone job's data replaces the earlier attempt's, never adds to it.
"""
from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import columns
from .config import ConfigError, flatten

MEASURES = columns.FLOAT_MEASURES  # every float measure of an episode
LOGGERS = ("none", "csv", "tensorboard", "mlflow", "wandb")
WANDB_MODES = ("online", "offline", "disabled")  # logger.mode; null: see wandb_mode
WANDB_ALIASES = {"dryrun": "offline", "run": "online"}  # W&B's older names, which WANDB_MODE may hold
log = logging.getLogger("dribble")


@dataclass
class LoggerConfig:
    """``logger``: which tracker a job also writes to (the tables are always written)."""

    name: str = "none"  # none | csv | tensorboard | mlflow | wandb
    dir: Any = None  # where the tracker writes; null: the job's folder (tensorboard, wandb), the sweep's (mlflow)
    tracking_uri: Any = None  # mlflow: any tracking URI (a server, a database); null: sqlite:///DIR/mlflow.db
    project: Any = None  # wandb: the W&B project; null: dribble
    entity: Any = None  # wandb: the W&B team or user; null: the account's default
    mode: Any = None  # wandb: online | offline | disabled; null: WANDB_MODE, else online if logged in, else offline


class Logger:
    """No tracker (``logger=none``): the job's tables are its record; nothing more is written."""

    def log_run(self, table: pd.DataFrame, schedule: dict[str, np.ndarray] | None = None) -> None:
        """One run's (or one test's) per-episode rows: columns run, phase, episode and :data:`MEASURES`."""

    def finish(self, record: dict, files: list[Path]) -> None:
        """The job is written: its record and the files it wrote."""


class CSVLogger(Logger):
    """``logger=csv``: the job's episodes table also as text, ``episodes.csv`` beside ``episodes.parquet``
    (one row per run, phase and episode; the columns of :mod:`dribble.columns`)."""

    def __init__(self, job_dir: Path):
        self.path = Path(job_dir) / "episodes.csv"

    def finish(self, record, files):
        from .results import atomic_writer, load_table

        table = next((f for f in files if Path(f).name == "episodes.parquet"), None)
        if table is None:
            return
        with atomic_writer(self.path) as f:
            f.write(load_table(table).to_csv(index=False).encode())


class TensorBoardLogger(Logger):
    """One TensorBoard run folder per replicate, as CleanRL's ``runs/NAME``: ``ROOT/METHOD__seedS__runR``
    (``ROOT`` is ``JOB_DIR/tensorboard``, or ``dir`` with the job's key appended to each name), scalars
    ``PHASE/MEASURE`` against the episode as the step, so ``tensorboard --logdir SWEEP_DIR`` draws a
    configuration's seeds and runs over each other in one chart; each folder's ``hparams`` are the
    config with the run's final-window means. A redone job replaces its folders, never appends to them.

    Events are tensorboardX's protocol buffers, one event per episode holding every measure of it, written
    in this process (without SummaryWriter's queue and one event per value: ten times slower)."""

    def __init__(self, cfg: dict, job_dir: Path, out: Any, method: str, key: str):
        try:
            from tensorboardX.proto import event_pb2, summary_pb2
            from tensorboardX.record_writer import RecordWriter
        except ImportError:
            raise ConfigError("logger", "tensorboard", "tensorboardX installed (pip install 'dribble-rl[tracking]')") \
                from None
        self.event, self.summary, self.time, self.record_writer = event_pb2.Event, summary_pb2.Summary, time.time, \
            RecordWriter
        self.root = Path(out) if out else Path(job_dir) / "tensorboard"
        if not out:  # the job's own folder: whatever an earlier attempt of the job wrote goes
            shutil.rmtree(self.root, ignore_errors=True)
        self.root.mkdir(parents=True, exist_ok=True)
        self.prefix = f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', method)}__seed{cfg.get('seed', 0)}"
        self.suffix = f"__{key[:8]}" if out else ""  # a shared folder: the job's own names
        self.writers: dict[int, Any] = {}
        self.finals: dict[int, dict[str, float]] = {}
        self.hparams = {k: v for k, v in flatten(cfg).items() if v is not None and k != "store"}

    def folder(self, run: int) -> Path:
        return self.root / f"{self.prefix}__run{run}{self.suffix}"

    def _writer(self, run: int):
        if run not in self.writers:  # a run's folder is made new: a redone job's events replace the old ones
            import socket

            folder = self.folder(run)
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
            path = folder / f"events.out.tfevents.{int(time.time())}.{socket.gethostname()}.{os.getpid()}"
            self.writers[run] = self.record_writer(str(path))
            self.writers[run].write(self.event(wall_time=time.time(), file_version="brain.Event:2").SerializeToString())
        return self.writers[run]

    def log_run(self, table, schedule=None):
        from .measures import final_window

        value = self.summary.Value
        for (phase, run), rows in table.groupby(["phase", "run"], sort=False, observed=True):
            writer, now = self._writer(int(run)), self.time()
            columns = {f"{phase}/{m}": rows[m].to_numpy(dtype=float) for m in MEASURES}
            columns.update({f"{phase}/{k}": np.asarray(v, dtype=float)[:len(rows)] for k, v in (schedule or {}).items()})
            for e, step in enumerate(rows["episode"].to_numpy()):
                values = [value(tag=tag, simple_value=float(col[e])) for tag, col in columns.items()]
                writer.write(self.event(wall_time=now, step=int(step), summary=self.summary(value=values)).SerializeToString())
            writer.flush()
            if phase == "train":  # the run's final window: episodes ceil(0.7 K)..K
                late = rows[rows["episode"] >= final_window(int(rows["episode"].max()))[0]]
                self.finals[int(run)] = {f"final/{m}": float(late[m].mean()) for m in MEASURES}

    def finish(self, record, files):
        from tensorboardX import SummaryWriter

        for run, writer in self.writers.items():
            writer.close()
            with SummaryWriter(str(self.folder(run))) as w:  # the config as hparams, the run's final values as metrics
                w.add_hparams(self.hparams, self.finals.get(run) or {"final/none": 0.0}, name="hparams")


class MLflowLogger(Logger):
    """``logger=mlflow`` through MLflow's client (:mod:`dribble.mlflow_tracking`): in a sweep the
    collection logs every job once it is done; a single run logs itself when it ends. Checked when the
    job starts: MLflow installed, the experiment name and the params MLflow takes."""

    def __init__(self, cfg: dict, job_dir: Path, sweep_dir: Path | None):
        from .mlflow_tracking import check_installed, experiment_name, params

        check_installed()
        experiment_name(cfg), params(cfg)  # refused now, not after the job
        self.cfg, self.job_dir, self.single = cfg, Path(job_dir), sweep_dir is None
        self.tables: list[pd.DataFrame] = []

    def log_run(self, table, schedule=None):
        if self.single:
            self.tables.append(table)

    def finish(self, record, files):
        if self.single:
            from .mlflow_tracking import Tracker

            Tracker(self.cfg, self.job_dir, None).log_job(self.job_dir, record, self.cfg, self.tables)


def wandb_logged_in() -> bool:
    """Whether this user has W&B credentials: ``WANDB_API_KEY`` (or ``WANDB_IDENTITY_TOKEN_FILE``) set, or an
    entry for W&B's host (``WANDB_BASE_URL``'s, by default api.wandb.ai) in the netrc file (``NETRC`` or
    ``~/.netrc``), where ``wandb login`` writes the key. Read here, without asking W&B's server."""
    import netrc
    from urllib.parse import urlsplit

    if os.environ.get("WANDB_API_KEY") or os.environ.get("WANDB_IDENTITY_TOKEN_FILE"):
        return True
    host = urlsplit(os.environ.get("WANDB_BASE_URL") or "https://api.wandb.ai").hostname
    path = os.environ.get("NETRC") or Path.home() / (".netrc" if os.name != "nt" else "_netrc")
    try:
        return bool(host) and netrc.netrc(str(path)).authenticators(host) is not None
    except (OSError, netrc.NetrcParseError):
        return False


def wandb_mode(mode: Any = None) -> str:
    """``logger.mode`` if set; else ``WANDB_MODE`` if set (W&B's own variable, as W&B reads it); else
    ``online`` for a user who has logged in (:func:`wandb_logged_in`), ``offline`` for anyone else: a job
    never asks for an account, nor sends anything, unless its user has one."""
    if mode is not None:
        if mode not in WANDB_MODES:
            raise ConfigError("logger.mode", mode, f"null or one of {', '.join(WANDB_MODES)}")
        return str(mode)
    env = os.environ.get("WANDB_MODE")
    if env:
        if env not in (*WANDB_MODES, *WANDB_ALIASES):
            raise ConfigError("WANDB_MODE", env, f"one of {', '.join((*WANDB_MODES, *WANDB_ALIASES))}")
        return WANDB_ALIASES.get(env, env)
    return "online" if wandb_logged_in() else "offline"


class WandbLogger(Logger):
    """``logger=wandb``: one W&B run per replicate, as :class:`TensorBoardLogger` has one folder per
    replicate: named ``METHOD__seedS__runR``, in the group of its configuration (``METHOD__DIGEST``: the
    jobs that differ only in seed or shard share it, :func:`dribble.replicates.configuration_of`) with
    ``job_type`` ``train`` (``test`` for a job that only tests a given policy), the job's flattened config as
    its config, ``PHASE/MEASURE`` per episode against ``episode`` (``define_metric``'s ``step_metric``; eps
    and beta of the schedules too), the run's final-window means, score and whether it is the job's best
    run in its summary, and the job's files (``episodes.parquet``, ``policies/``, ``learning_curve.png``)
    as an artifact of type ``results``, referenced in the job's folder, not copied.

    Runs are written under ``DIR/wandb`` (``DIR`` is the job's folder, or ``logger.dir``), offline unless
    :func:`wandb_mode` says otherwise (``wandb sync DIR/wandb/offline-run-*`` uploads them later). The runs
    are made and logged when the job is done, from its tables: a failed job leaves no half-logged run. A
    redone job replaces its runs: the earlier attempt's folders go when the job starts (with ``logger.dir``,
    those named with the job's key), and, online, its runs in the project are deleted."""

    SETTINGS = dict(silent=True, console="off", save_code=False, disable_git=True, x_disable_stats=True,
                    x_disable_meta=True, x_disable_machine_info=True, x_save_requirements=False)
    """No console capture, code, git state, system metrics, machine facts or package list: the job's own
    record has what it needs, and each of them costs time (or, online, a request) per run."""

    def __init__(self, cfg: dict, job_dir: Path, node: Any, method: str, key: str):
        if importlib.util.find_spec("wandb") is None:
            raise ConfigError("logger", "wandb", "wandb installed (pip install 'dribble-rl[tracking]')")
        from .replicates import configuration_of

        self.mode, self.cfg, self.job_dir = wandb_mode(node.get("mode")), cfg, Path(job_dir)
        self.project, self.entity = str(node.get("project") or "dribble"), node.get("entity") or None
        if len(self.project) > 128 or any(c in self.project for c in "/\\#?%:"):  # W&B refuses it at wandb.init
            raise ConfigError("logger.project", self.project, "a W&B project name: at most 128 characters, none of "
                                                              "/ \\ # ? % :")
        self.root = Path(node.get("dir") or job_dir)  # W&B writes into ROOT/wandb
        label = re.sub(r"[^A-Za-z0-9_.-]+", "_", method)
        self.prefix = f"{label}__seed{cfg.get('seed', 0)}"
        digest = hashlib.sha256(configuration_of(cfg).encode()).hexdigest()[:8]
        self.group = f"{label}__{digest}"
        self.tag = f"{key[:8]}-" if node.get("dir") else ""  # a shared folder: the job's runs named by its key
        self.tables: list[tuple[pd.DataFrame, dict]] = []
        self._replace_earlier(bool(node.get("dir")))

    def _earlier(self, shared: bool) -> list[Path]:
        """The run folders of an earlier attempt of this job (``run-DATE-ID``, ``offline-run-DATE-ID``)."""
        folder = self.root / "wandb"
        if not folder.is_dir():
            return []
        pattern = f"*run-*-{self.tag}*" if shared else "*run-*"
        return [p for p in folder.glob(pattern) if p.is_dir() and not p.is_symlink()]

    def _replace_earlier(self, shared: bool) -> None:
        earlier = self._earlier(shared)
        if earlier and self.mode == "online":
            ids = [re.fullmatch(r"(?:offline-)?run-\d{8}_\d{6}-(.+)", p.name) for p in earlier]
            self._delete_runs([m.group(1) for m in ids if m])
        if shared:
            for p in earlier:
                shutil.rmtree(p, ignore_errors=True)
        else:  # the job's own folder: whatever an earlier attempt of the job wrote goes
            shutil.rmtree(self.root / "wandb", ignore_errors=True)

    def _delete_runs(self, ids: list[str]) -> None:
        """An earlier attempt's runs deleted from the project (those logged online, or synced since); one
        that is not there (an offline run never synced) is left alone. The job goes on whatever fails."""
        import wandb

        deleted = 0
        try:
            api = wandb.Api()
            path = f"{self.entity or api.default_entity}/{self.project}"
        except Exception as e:  # noqa: BLE001 - no credentials W&B takes, no network: said, not raised
            log.warning("wandb: the earlier attempt's runs were not deleted (%s: %s)", type(e).__name__, e)
            return
        for run_id in ids:
            try:
                api.run(f"{path}/{run_id}").delete()
                deleted += 1
            except Exception:  # noqa: BLE001 - not in the project (never synced), or unreachable
                pass
        log.info("wandb: %d of the earlier attempt's %d runs deleted from %s", deleted, len(ids), path)

    def log_run(self, table, schedule=None):
        self.tables.append((table, dict(schedule or {})))

    def _histories(self) -> dict[int, tuple[list[int], dict[str, np.ndarray]]]:
        """Each run's episodes and its columns ``PHASE/NAME``, one entry per episode (NaN where a phase has
        no such episode): its training and its test logged as one row per episode."""
        parts: dict[int, list[pd.DataFrame]] = {}
        for table, schedule in self.tables:
            for (phase, run), rows in table.groupby(["phase", "run"], sort=False, observed=True):
                frame = rows[["episode", *MEASURES]].set_index("episode").add_prefix(f"{phase}/")
                for name, values in schedule.items():
                    frame[f"{phase}/{name}"] = np.asarray(values, dtype=float)[:len(rows)]
                parts.setdefault(int(run), []).append(frame)
        out = {}
        for run, frames in parts.items():
            merged = pd.concat(frames, axis=1).sort_index()
            out[run] = (merged.index.astype(int).tolist(), {c: merged[c].to_numpy(dtype=float) for c in merged})
        return out

    def _finals(self, run: int) -> dict[str, float]:
        from .measures import final_window

        rows = pd.concat([t[(t["phase"] == "train") & (t["run"] == run)] for t, _ in self.tables])
        if not len(rows):
            return {}
        late = rows[rows["episode"] >= final_window(int(rows["episode"].max()))[0]]
        return {f"final/{m}": float(late[m].mean()) for m in MEASURES}

    def finish(self, record, files):
        import secrets

        import wandb

        # the process's W&B settings first: W&B starts its service (and, online, its own telemetry) by them
        wandb.setup(settings=wandb.Settings(mode=self.mode, **self.SETTINGS))
        config = {k: v for k, v in flatten(self.cfg).items() if k != "store"}
        trains = any((t["phase"] == "train").any() for t, _ in self.tables)
        scores = {int(k): v for k, v in (record.get("scores") or {}).items()}
        artifact = f"{self.prefix}-{str(record.get('key', ''))[:8]}"
        histories = self._histories()
        for run, (episodes, columns) in sorted(histories.items()):
            run_id = f"{self.tag}{secrets.token_hex(4)}" if self.tag else None
            with wandb.init(project=self.project, entity=self.entity, dir=str(self.root), mode=self.mode,
                            id=run_id, name=f"{self.prefix}__run{run}", group=self.group,
                            job_type="train" if trains else "test", config=config,
                            tags=[str(self.cfg.get("experiment_name", "default"))], reinit="create_new",
                            settings=wandb.Settings(**self.SETTINGS)) as w:
                w.define_metric("episode")
                for phase in ("train", "test"):
                    w.define_metric(f"{phase}/*", step_metric="episode")
                names, values = list(columns), np.column_stack(list(columns.values()))
                for episode, row in zip(episodes, values.tolist()):
                    w.log({"episode": episode, **{n: v for n, v in zip(names, row) if v == v}})  # v == v: not NaN
                summary = {**self._finals(run), "score": scores.get(run), "best_run": run == record.get("best_run")}
                w.summary.update({k: v for k, v in summary.items() if v is not None})
                results = wandb.Artifact(artifact, type="results", metadata={"key": record.get("key")})
                for f in map(Path, files):
                    if f.is_file():  # the job's file where it is (immutable: not copied into W&B's staging)
                        name = f.relative_to(self.job_dir).as_posix() if f.is_relative_to(self.job_dir) else f.name
                        results.add_file(str(f), name=name, policy="immutable")
                w.log_artifact(results)
        if self.mode == "offline" and histories:
            log.info("wandb: %d offline runs in %s (to upload them: wandb sync %s)", len(histories),
                     self.root / "wandb", self.root / "wandb" / "offline-run-*")


def make_logger(cfg, job_dir: Path, sweep_dir: Path | None, method: str = "", key: str = "") -> Logger:
    """The job's logger from its ``logger`` config (checked: an unknown name is one line); ``method`` and
    ``key`` (the job's label and key) name a tracker's runs."""
    from omegaconf import OmegaConf

    node = cfg.get("logger") or {"name": "none"}
    name = node.get("name", "none")
    if name not in LOGGERS:
        raise ConfigError("logger.name", name, f"one of {', '.join(LOGGERS)}")
    if name == "none":
        return Logger()
    if name == "csv":
        return CSVLogger(job_dir)
    plain = OmegaConf.to_container(cfg, resolve=False)
    if name == "tensorboard":
        return TensorBoardLogger(plain, job_dir, node.get("dir"), method or "job", key or "")
    if name == "wandb":
        return WandbLogger(plain, job_dir, node, method or "job", key or "")
    return MLflowLogger(plain, job_dir, sweep_dir)


class TimedLogger:
    """A job's logger, and the seconds the job spent in it (``job.json``'s ``logger_seconds``: what
    tracking cost), its making included."""

    def __init__(self, cfg, job_dir: Path, sweep_dir: Path | None, method: str = "", key: str = ""):
        t0 = time.perf_counter()
        self.logger = make_logger(cfg, job_dir, sweep_dir, method, key)
        self.seconds = time.perf_counter() - t0

    def log_run(self, table: pd.DataFrame, schedule: dict[str, np.ndarray] | None = None) -> None:
        t0 = time.perf_counter()
        self.logger.log_run(table, schedule)
        self.seconds += time.perf_counter() - t0

    def finish(self, record: dict, files: list[Path]) -> None:
        t0 = time.perf_counter()
        self.logger.finish(record, files)
        self.seconds += time.perf_counter() - t0
