"""Experiment trackers for a job's per-episode results: ``logger=csv`` (the tables alone, the default),
``logger=tensorboard`` and ``logger=mlflow``.

A logger is handed each run's per-episode table once the run is done (and the test protocol's
once it is done), never a step: the compiled episodes run exactly as without it. Writers:

- tensorboard: ``tensorboardX.SummaryWriter`` event files under ``JOB_DIR/tensorboard`` (no torch):
  scalars ``PHASE/run_R/MEASURE`` per episode (the episode is the step), eps and beta of the training
  schedule, and the flattened config as hparams;
- mlflow: MLflow's local file store, no server: ``SWEEP_OR_JOB_DIR/mlruns``; one MLflow run per job (its
  flattened config as params, the per-episode measures averaged over its runs and those of its test as
  metrics ``train/MEASURE``, ``test/MEASURE``, the job's tables and figures as artifacts), nested under
  one run of the sweep.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .config import ConfigError, flatten

MEASURES = ("t_dp", "pct_t_fs", "reward_x", "reward_y", "reward_theta", "fitness")
LOGGERS = ("csv", "tensorboard", "mlflow")


@dataclass
class LoggerConfig:
    """``logger``: which tracker a job also writes to (the tables are always written)."""

    name: str = "csv"  # csv | tensorboard | mlflow
    dir: Any = None  # where the tracker writes; null: the job's folder (tensorboard), the sweep's (mlflow)


class Logger:
    """The csv logger: the job's tables are its record; nothing more is written."""

    def log_run(self, table: pd.DataFrame, schedule: dict[str, np.ndarray] | None = None) -> None:
        """One run's (or one test's) per-episode rows: columns run, phase, episode and :data:`MEASURES`."""

    def finish(self, record: dict, files: list[Path]) -> None:
        """The job is written: its record and the files it wrote."""


class TensorBoardLogger(Logger):
    """Event files of tensorboardX's protocol buffers, one event per episode holding every measure of it:
    written in this process, without SummaryWriter's queue and one event per value (ten times slower)."""

    def __init__(self, cfg: dict, job_dir: Path, out: Any):
        try:
            from tensorboardX.proto import event_pb2, summary_pb2
            from tensorboardX.record_writer import RecordWriter
        except ImportError:
            raise ConfigError("logger", "tensorboard", "tensorboardX installed (pip install 'dribble-rl[tracking]')") \
                from None
        import socket
        import time

        self.event, self.summary, self.time = event_pb2.Event, summary_pb2.Summary, time.time
        self.dir = Path(out) if out else Path(job_dir) / "tensorboard"
        self.dir.mkdir(parents=True, exist_ok=True)
        path = self.dir / f"events.out.tfevents.{int(time.time())}.{socket.gethostname()}.{os.getpid()}"
        self.writer = RecordWriter(str(path))
        self.writer.write(self.event(wall_time=time.time(), file_version="brain.Event:2").SerializeToString())
        self.hparams = {k: v for k, v in flatten(cfg).items() if v is not None and k != "store"}

    def log_run(self, table, schedule=None):
        value, now = self.summary.Value, self.time()
        for (phase, run), rows in table.groupby(["phase", "run"], sort=False, observed=True):
            columns = {f"{phase}/run_{run}/{m}": rows[m].to_numpy(dtype=float) for m in MEASURES}
            columns.update({f"{phase}/run_{run}/{k}": np.asarray(v, dtype=float)[:len(rows)]
                            for k, v in (schedule or {}).items()})
            for e, step in enumerate(rows["episode"].to_numpy()):
                values = [value(tag=tag, simple_value=float(col[e])) for tag, col in columns.items()]
                self.writer.write(self.event(wall_time=now, step=int(step),
                                             summary=self.summary(value=values)).SerializeToString())
        self.writer.flush()

    def finish(self, record, files):
        self.writer.close()
        from tensorboardX import SummaryWriter

        with SummaryWriter(str(self.dir)) as w:  # the config as hparams, with the final values as metrics
            final = {f"final/{k}": float(v) for k, v in (record.get("final") or {}).items()}
            w.add_hparams(self.hparams, final or {"final/none": 0.0}, name="hparams")


class MLflowLogger(Logger):
    """One MLflow run per job in a local file store (no server, no database), nested under one run of
    the sweep. Metrics are the per-episode measures averaged over the job's runs (``train/MEASURE``;
    each run's own rows are in the ``episodes.parquet`` artifact) and the test protocol's episodes
    (``test/MEASURE``).

    MLflow's client makes the experiment, the runs, their params, tags and artifacts. The metric
    histories are written straight into the file store's text files, one append per metric, in the
    lines its own writer appends (``TIMESTAMP VALUE STEP``) and its reader parses: the file store
    resolves the run's folder and opens the file again for every value (``log_batch`` included),
    about 60 us a value, 0.7 s a job of the paper's profile. A store that is not laid out as the file
    store's gets the client's ``log_batch``."""

    def __init__(self, cfg: dict, job_dir: Path, out: Any, sweep_dir: Path | None):
        os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")  # MLflow's own local store, kept for this use
        try:
            import mlflow
        except ImportError:
            raise ConfigError("logger", "mlflow", "mlflow installed (pip install 'dribble-rl[tracking]')") from None
        self.mlflow = mlflow
        self.root = root = (Path(out) if out else (sweep_dir or Path(job_dir))).resolve()
        root.mkdir(parents=True, exist_ok=True)
        self.client = mlflow.tracking.MlflowClient(tracking_uri=(root / "mlruns").as_uri())
        name = str(cfg.get("experiment_name", "default"))
        with self._store():  # the jobs of a sweep share the experiment and the sweep's run
            experiment = self.client.get_experiment_by_name(name)
            self.experiment_id = experiment.experiment_id if experiment else self.client.create_experiment(name)
            tags = {"mlflow.runName": Path(job_dir).name}
            if sweep_dir:
                tags["mlflow.parentRunId"] = self._sweep_run(Path(sweep_dir))
        self.run_id = self.client.create_run(self.experiment_id, tags=tags).info.run_id
        self.run_dir = self._file_store_run_dir()
        params = [mlflow.entities.Param(k[:250], str(v)[:500]) for k, v in flatten(cfg).items() if k != "store"]
        for i in range(0, len(params), 100):
            self.client.log_batch(self.run_id, params=params[i:i + 100])
        self.train: list[pd.DataFrame] = []

    def _store(self):
        """An exclusive, waiting lock on the store's shared entries (fcntl, beside it)."""
        import contextlib
        import fcntl

        @contextlib.contextmanager
        def held():
            with open(self.root / "mlruns.lock", "a") as f:
                fcntl.flock(f, fcntl.LOCK_EX)
                try:
                    yield
                finally:
                    fcntl.flock(f, fcntl.LOCK_UN)
        return held()

    def _sweep_run(self, sweep_dir: Path) -> str:
        """The sweep's run, shared by its jobs: its id is kept beside the store."""
        marker = self.root / "mlflow_sweep_run"
        if marker.exists():
            return marker.read_text().strip()
        run = self.client.create_run(self.experiment_id, tags={"mlflow.runName": sweep_dir.name})
        marker.write_text(run.info.run_id)
        return run.info.run_id

    def log_run(self, table, schedule=None):
        if (table["phase"] == "train").all():
            self.train.append(table)  # averaged over the runs when the job is done
            return
        self._log_series(table, "test")

    def _file_store_run_dir(self) -> Path | None:
        """The run's folder in MLflow's file store (``mlruns/EXPERIMENT/RUN`` holding ``meta.yaml`` and
        ``metrics/``), or None when the store is not laid out so."""
        run_dir = self.root / "mlruns" / str(self.experiment_id) / self.run_id
        return run_dir if (run_dir / "meta.yaml").is_file() and (run_dir / "metrics").is_dir() else None

    def _log_series(self, rows: pd.DataFrame, phase: str) -> None:
        """The measures of ``rows`` as metrics ``PHASE/MEASURE``, the episode as the step, timestamp 0."""
        steps = rows["episode"].to_numpy(dtype=np.int64).tolist()
        series = {f"{phase}/{m}": rows[m].to_numpy(dtype=float).tolist() for m in MEASURES}
        if self.run_dir is None:
            Metric = self.mlflow.entities.Metric
            metrics = [Metric(key, v, 0, s) for key, values in series.items() for s, v in zip(steps, values)]
            for i in range(0, len(metrics), 1000):
                self.client.log_batch(self.run_id, metrics=metrics[i:i + 1000])
            return
        for key, values in series.items():  # the file store's line: f"{timestamp} {value} {step}"
            path = self.run_dir / "metrics" / key
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "a") as f:
                f.write("".join(f"0 {v} {s}\n" for v, s in zip(values, steps)))

    def finish(self, record, files):
        if self.train:
            mean = pd.concat(self.train).groupby("episode", sort=True)[list(MEASURES)].mean().reset_index()
            self._log_series(mean, "train")
        for path in files:
            if Path(path).exists():
                self.client.log_artifact(self.run_id, str(path))
        self.client.set_terminated(self.run_id)


def make_logger(cfg, job_dir: Path, sweep_dir: Path | None) -> Logger:
    """The job's logger from its ``logger`` config (checked: an unknown name is one line)."""
    from omegaconf import OmegaConf

    node = cfg.get("logger") or {"name": "csv"}
    name = node.get("name", "csv")
    if name not in LOGGERS:
        raise ConfigError("logger.name", name, f"one of {', '.join(LOGGERS)}")
    if name == "csv":
        return Logger()
    plain = OmegaConf.to_container(cfg, resolve=False)
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    if name == "tensorboard":
        return TensorBoardLogger(plain, job_dir, node.get("dir"))
    return MLflowLogger(plain, job_dir, node.get("dir"), sweep_dir)
