"""Experiment trackers for a job's per-episode results: ``logger=none`` (the tables alone, the default),
``logger=csv`` (also the job's table as text, ``JOB_DIR/episodes.csv``), ``logger=tensorboard`` and
``logger=mlflow``.

A logger is handed each run's per-episode table once the run is done (and the test protocol's
once it is done), never a step: the compiled episodes run exactly as without it. Writers:

- tensorboard: tensorboardX event files (no torch), one run folder per replicate under
  ``JOB_DIR/tensorboard`` (``METHOD__seedS__runR``): scalars ``PHASE/MEASURE`` per episode (the episode
  is the step), eps and beta of the schedules, and the flattened config as hparams;
- mlflow: through MLflow's client (:mod:`dribble.mlflow_tracking`), by default into a SQLite file in the
  sweep's (a single job's) folder: one MLflow run per job (its flattened config as params, the per-episode
  measures averaged over its runs and those of its test as metrics ``train/MEASURE``, ``test/MEASURE``,
  the job's tables and figures as artifacts), nested under one run of the sweep; logged by the
  collection in a sweep, by the job itself in a single run.
"""
from __future__ import annotations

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
LOGGERS = ("none", "csv", "tensorboard", "mlflow")


@dataclass
class LoggerConfig:
    """``logger``: which tracker a job also writes to (the tables are always written)."""

    name: str = "none"  # none | csv | tensorboard | mlflow
    dir: Any = None  # where the tracker writes; null: the job's folder (tensorboard), the sweep's (mlflow)
    tracking_uri: Any = None  # mlflow: any tracking URI (a server, a database); null: sqlite:///DIR/mlflow.db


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
