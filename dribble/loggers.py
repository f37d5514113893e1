"""Experiment trackers for a job's per-episode results: ``logger=none`` (the tables alone, the default),
``logger=csv`` (also the job's table as text, ``JOB_DIR/episodes.csv``), ``logger=tensorboard`` and
``logger=mlflow``.

A logger is handed each run's per-episode table once the run is done (and the test protocol's
once it is done), never a step: the compiled episodes run exactly as without it. Writers:

- tensorboard: tensorboardX event files (no torch), one run folder per replicate under
  ``JOB_DIR/tensorboard`` (``METHOD__seedS__runR``): scalars ``PHASE/MEASURE`` per episode (the episode
  is the step), eps and beta of the schedules, and the flattened config as hparams;
- mlflow: MLflow's local file store, no server: ``SWEEP_OR_JOB_DIR/mlruns``, written in its own layout
  and formats without importing MLflow; one MLflow run per job (its flattened config as params, the
  per-episode measures averaged over its runs and those of its test as metrics ``train/MEASURE``,
  ``test/MEASURE``, the job's tables and figures as artifacts), nested under one run of the sweep.
"""
from __future__ import annotations

import contextlib
import importlib.util
import os
import posixpath
import random
import re
import shutil
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import columns
from .config import ConfigError, flatten
from .locks import waiting

MEASURES = tuple(c.name for c in columns.MEASURE_COLUMNS.values()  # every float measure of an episode
                 if c.dtype == "float64")
LOGGERS = ("none", "csv", "tensorboard", "mlflow")


@dataclass
class LoggerConfig:
    """``logger``: which tracker a job also writes to (the tables are always written)."""

    name: str = "none"  # none | csv | tensorboard | mlflow
    dir: Any = None  # where the tracker writes; null: the job's folder (tensorboard), the sweep's (mlflow)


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
    """One MLflow run per job in MLflow's local file store (no server, no database), nested under one run
    of the sweep. Metrics are the per-episode measures averaged over the job's runs (``train/MEASURE``;
    each run's own rows are in the ``episodes.parquet`` artifact) and the test protocol's episodes,
    averaged over the tested runs (``test/MEASURE``; one run's when one is tested: ``evaluate.runs``).

    The store is written here without importing MLflow (its import, once a process, pulls in a web
    framework and modules a job never uses), in the layout and formats its ``FileStore`` writes and
    reads (``mlflow/store/tracking/file_store.py``):

    - ``mlruns/0`` (the ``Default`` experiment) and ``mlruns/.trash``, as the store makes a missing root;
    - ``mlruns/EXPERIMENT/meta.yaml``: the experiment named ``experiment_name``, made with an 18-digit id
      when the store has none of that name;
    - ``mlruns/EXPERIMENT/RUN/``: ``meta.yaml`` (the run's status, times and artifact URI), ``params/KEY``
      and ``tags/KEY`` (a file a key, the value its text), ``metrics/KEY`` (a line ``TIMESTAMP VALUE
      STEP`` a value: timestamp 0, the episode as the step), ``artifacts/`` (copies of the job's files).

    Jobs in other processes share the store: the root, the experiment and the sweep's run are made under
    a lock; a new folder appears whole (built beside the store, then renamed into it) and a ``meta.yaml``
    is replaced in one rename, so a reader never sees half of either."""

    def __init__(self, cfg: dict, job_dir: Path, out: Any, sweep_dir: Path | None):
        if importlib.util.find_spec("mlflow") is None:  # what reads the store back; not imported here
            raise ConfigError("logger", "mlflow", "mlflow installed (pip install 'dribble-rl[tracking]')")
        self.root = root = store_root(out, sweep_dir or Path(job_dir))
        self.mlruns = root / "mlruns"
        root.mkdir(parents=True, exist_ok=True)
        self.context = _context_tags()
        name, params = _experiment_name(cfg), _params(cfg)  # checked before anything is written
        tags = {**self.context, "mlflow.runName": Path(job_dir).name}
        with waiting(root / STORE_LOCK):  # the jobs of a sweep share the root, the experiment and the sweep's run
            self._open_root()
            self.experiment_id, self.artifact_location = self._experiment(name)
            if sweep_dir:
                tags["mlflow.parentRunId"] = self._sweep_run(Path(sweep_dir))
        location = _local_path(self.artifact_location)  # checked before the run is made
        self.meta = self._create_run(tags, params)
        self.run_id = self.meta["run_id"]
        self.run_dir = self.mlruns / self.experiment_id / self.run_id
        self.artifacts = location / self.run_id / "artifacts"  # the run's artifact_uri
        self.train: list[pd.DataFrame] = []
        self.tests: list[pd.DataFrame] = []

    @contextlib.contextmanager
    def _new_folder(self, dest: Path):
        """A folder of the store that appears whole: built beside the store, then renamed into it."""
        tmp = self.root / f".mlruns-{uuid.uuid4().hex}"
        tmp.mkdir()
        try:
            yield tmp
            os.rename(tmp, dest)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    def _open_root(self) -> None:
        """The store's root as FileStore makes a missing one: the default experiment ``0`` (where
        ``mlflow.start_run`` and ``mlflow.search_runs`` look without an experiment) and ``.trash``."""
        if self.mlruns.is_dir():
            return
        with self._new_folder(self.mlruns) as tmp:
            (tmp / "0").mkdir()
            _write_yaml(tmp / "0" / "meta.yaml", self._experiment_meta("0", "Default"))
            (tmp / ".trash").mkdir()

    def _experiment_meta(self, experiment_id: str, name: str) -> dict:
        """An experiment's ``meta.yaml``: ``dict(Experiment)`` without its tags, as FileStore writes it."""
        now = _millis()
        return {"artifact_location": f"{self.mlruns.as_uri()}/{experiment_id}", "creation_time": now,
                "effective_trace_archival_retention": None, "experiment_id": experiment_id,
                "last_update_time": now, "lifecycle_stage": "active", "name": name, "trace_location": None,
                "workspace": "default"}

    def _experiment(self, name: str) -> tuple[str, str]:
        """The id and artifact location of the experiment named ``name``, made when the store has none."""
        for meta in self._experiments():
            if meta.get("name") == name:
                if meta.get("lifecycle_stage") != "active":
                    raise ConfigError("experiment_name", name, f"an experiment not deleted in {self.mlruns} "
                                                               "(restore it, or remove it from .trash)")
                return str(meta["experiment_id"]), meta["artifact_location"]
        experiment_id = _experiment_id()
        meta = self._experiment_meta(experiment_id, name)
        with self._new_folder(self.mlruns / experiment_id) as tmp:
            _write_yaml(tmp / "meta.yaml", meta)
        return experiment_id, meta["artifact_location"]

    def _experiments(self):
        """The ``meta.yaml`` of each experiment in the store, active (a folder of it) or deleted (in .trash)."""
        for path in (*self.mlruns.glob("*/meta.yaml"), *(self.mlruns / ".trash").glob("*/meta.yaml")):
            yield _read_yaml(path) or {}

    def _sweep_run(self, sweep_dir: Path) -> str:
        """The sweep's run, shared by its jobs: its id is kept beside the store."""
        marker = self.root / SWEEP_RUN
        if marker.exists():
            return marker.read_text().strip()
        run_id = self._create_run({**self.context, "mlflow.runName": sweep_dir.name}, {})["run_id"]
        marker.write_text(run_id)
        return run_id

    def _create_run(self, tags: dict[str, str], params: dict[str, str]) -> dict:
        """A new RUNNING run of the experiment, whole: the run's ``meta.yaml`` (``RunInfo`` as FileStore
        persists it; the user is the ``mlflow.user`` tag, as MlflowClient.create_run takes it), the
        folders its reader requires, the params and tags."""
        run_id = uuid.uuid4().hex
        meta = {"artifact_uri": f"{self.artifact_location.rstrip('/')}/{run_id}/artifacts", "end_time": None,
                "entry_point_name": "", "experiment_id": self.experiment_id, "lifecycle_stage": "active",
                "run_id": run_id, "run_name": tags["mlflow.runName"], "source_name": "", "source_type": _LOCAL,
                "source_version": "", "start_time": _millis(), "status": _RUNNING, "tags": [],
                "user_id": tags["mlflow.user"]}
        with self._new_folder(self.mlruns / self.experiment_id / run_id) as tmp:
            for folder in ("metrics", "params", "artifacts"):
                (tmp / folder).mkdir()
            _write_values(tmp / "params", params)
            _write_values(tmp / "tags", tags)
            _write_yaml(tmp / "meta.yaml", meta)
        return meta

    def log_run(self, table, schedule=None):
        if (table["phase"] == "train").all():
            self.train.append(table)  # averaged over the runs when the job is done
        else:
            self.tests.append(table)  # so are the tested runs

    def _log_series(self, rows: pd.DataFrame, phase: str) -> None:
        """The measures of ``rows`` as metrics ``PHASE/MEASURE``, the episode as the step, timestamp 0:
        one append a metric of the lines FileStore appends (``f"{timestamp} {value} {step}"``), which
        reopens the file for every value."""
        steps = rows["episode"].to_numpy(dtype=np.int64).tolist()
        for m in MEASURES:
            path = self.run_dir / "metrics" / phase / m
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "a") as f:
                f.write("".join(f"0 {v} {s}\n" for v, s in zip(rows[m].to_numpy(dtype=float).tolist(), steps)))

    def finish(self, record, files):
        for phase, tables in (("train", self.train), ("test", self.tests)):
            if tables:
                mean = pd.concat(tables).groupby("episode", sort=True)[list(MEASURES)].mean().reset_index()
                self._log_series(mean, phase)
        self.artifacts.mkdir(parents=True, exist_ok=True)
        for path in map(Path, files):
            if path.exists():
                _copy_artifact(path, self.artifacts)
        _end_run(self.run_dir / "meta.yaml", self.meta, _FINISHED)


_RUNNING, _FINISHED, _FAILED = 1, 3, 4  # mlflow.entities.RunStatus: a run's meta.yaml holds the integer


SWEEP_RUN = "mlflow_sweep_run"  # beside the store: the id of the sweep's run, shared by its jobs
STORE_LOCK = "mlruns.lock"  # beside the store: taken while the shared entries are found or made


def store_root(out: Any, default: Path) -> Path:
    """The folder holding ``mlruns``: ``logger.dir``, or the sweep's (a single job's) folder."""
    return (Path(out) if out else Path(default)).resolve()


def _end_run(path: Path, meta: dict, status: int) -> None:
    """A run's ``meta.yaml`` with its status and end time, as ``MlflowClient.set_terminated`` writes them."""
    meta.update(status=status, end_time=_millis())
    _write_yaml(path, meta)


def end_sweep(cfg, sweep_dir: Path, failed: bool) -> None:
    """The multirun is over (its launching process calls this): the sweep's MLflow run ends as its jobs'
    runs do, FINISHED, or FAILED when a job failed or the collection did. No job can end it: none knows
    it is the last."""
    node = cfg.get("logger") or {}
    if node.get("name") != "mlflow":
        return
    root = store_root(node.get("dir"), sweep_dir)
    marker = root / SWEEP_RUN
    if not marker.is_file():
        return
    run_id = marker.read_text().strip()
    with waiting(root / STORE_LOCK):
        for path in (root / "mlruns").glob(f"*/{run_id}/meta.yaml"):
            _end_run(path, _read_yaml(path) or {}, _FAILED if failed else _FINISHED)
_LOCAL = 4  # mlflow.entities.SourceType.LOCAL: the source_type FileStore writes for every run
_NAME = re.compile(r"[/\w.\- :]*")  # the characters of a name the store's reader accepts (mlflow.utils.validation)


def _millis() -> int:
    return int(time.time() * 1000)


def _experiment_id() -> str:
    """A new experiment's id as MLflow makes it (``name_utils._generate_unique_integer_id``): the last
    18 digits of a uuid4, a random digit appended for each leading zero (dropped by ``int``)."""
    digits = str(uuid.uuid4().int)[-18:]
    zeros = len(digits) - len(digits.lstrip("0"))
    return str(int(digits + "".join(str(random.randint(0, 9)) for _ in range(zeros))))


def _context_tags() -> dict[str, str]:
    """The tags ``mlflow.start_run`` adds from its default context (user, entry point, source type); not
    the git context's, which reads the repository with GitPython."""
    import getpass

    try:
        user = getpass.getuser()
    except (KeyError, OSError):  # no login name and no passwd entry
        user = "unknown"
    return {"mlflow.user": user, "mlflow.source.name": sys.argv[0] if sys.argv and sys.argv[0] else "<console>",
            "mlflow.source.type": "LOCAL"}


def _experiment_name(cfg: dict) -> str:
    name = str(cfg.get("experiment_name", "default"))
    if not name.strip() or len(name) > 500:
        raise ConfigError("experiment_name", name, "an MLflow experiment name: not blank, at most 500 characters")
    return name


def _params(cfg: dict) -> dict[str, str]:
    """The flattened config as params (key[:250], str(value)[:500], ``store`` left out); a key the
    store's reader would refuse (it then fails on the whole run) is refused here."""
    params = {k[:250]: str(v)[:500] for k, v in flatten(cfg).items() if k != "store"}
    for key, value in params.items():
        norm = posixpath.normpath(key)
        if not _NAME.fullmatch(key) or norm != key or norm == "." or norm.startswith(("..", "/")):
            raise ConfigError(key, value, "a key MLflow takes as a param name: letters, digits, _ - . : / and "
                                          "spaces, a relative path without empty, '.' or '..' parts")
    return params


def _write_values(folder: Path, values: dict[str, str]) -> None:
    """Params or tags: a file a key (a key's '/' a subfolder), its text the value, no newline."""
    for key, value in values.items():
        path = folder / key
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", encoding="utf-8", newline="") as f:
            f.write(value)


def _write_yaml(path: Path, data: dict) -> None:
    """``data`` as MLflow's ``write_yaml`` dumps it, replacing ``path`` in one rename."""
    import yaml

    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}")
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        yaml.dump(data, f, default_flow_style=False, allow_unicode=True, sort_keys=True,
                  Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper))
    os.replace(tmp, path)


def _read_yaml(path: Path) -> Any:
    import yaml

    with open(path, encoding="utf-8") as f:
        return yaml.load(f, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def _local_path(uri: str) -> Path:
    """The folder of a ``file:`` URI (as MLflow's ``local_file_uri_to_path`` reads it on POSIX)."""
    from urllib.parse import unquote, urlparse

    parsed = urlparse(uri)
    if parsed.scheme not in ("", "file"):
        raise ConfigError("logger", "mlflow", f"an experiment keeping its artifacts in local files, not at {uri}")
    return Path(unquote(parsed.path))


def _copy_artifact(src: Path, folder: Path) -> None:
    """``src`` into ``folder`` as MLflow's local artifact repository logs a file: its bytes and stat
    (mode, times) into a hidden file, renamed over the name (its listing hides the prefix)."""
    tmp = folder / f".artifact.uploading.{uuid.uuid4().hex}"
    shutil.copy2(src, tmp)
    os.replace(tmp, folder / src.name)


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
    return MLflowLogger(plain, job_dir, node.get("dir"), sweep_dir)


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
