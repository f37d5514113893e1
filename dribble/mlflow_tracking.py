"""``logger=mlflow``: the jobs' results logged through MLflow's own client, ``MlflowClient``.

MLflow's recommended local backend is a database: by default a SQLite file in the sweep's folder
(``SWEEP_DIR/mlflow.db``, artifacts in ``SWEEP_DIR/mlartifacts``; a single job's folder for a single
run), or any tracking URI (``logger.tracking_uri``: a server, another database). A sweep's jobs are
logged by the process that collects the sweep, which holds their tables, once they are done: one import
of MLflow a sweep instead of one a job, and no two processes writing one SQLite file. A single run
logs itself when it ends.

What is logged: the experiment ``experiment_name``; one run for the sweep, and under it one run per job
(``mlflow.parentRunId``) named after its folder, with the flattened config as params, the per-episode
measures averaged over the job's runs (``train/MEASURE``) and over its tested runs (``test/MEASURE``)
against the episode as the step, with the wall time they were logged at, and the job's files as
artifacts. A job that is redone replaces its run (the old one is deleted), and collecting again
logs nothing twice: a job's run is tagged with its folder and its key (``dribble.job``,
``dribble.key``), and one with the same key is kept.
"""
from __future__ import annotations

import hashlib
import importlib.util
import logging
import posixpath
import re
import sys
import time
from pathlib import Path
from typing import Any, Iterable

import pandas as pd

from . import columns
from .config import ConfigError, flatten

log = logging.getLogger("dribble")
BATCH_METRICS, BATCH_PARAMS = 1000, 100  # MLflow's limits on one log_batch
MEASURES = columns.FLOAT_MEASURES
DB_NAME, ARTIFACTS = "mlflow.db", "mlartifacts"
_NAME = re.compile(r"[/\w.\- :]*")  # the characters of a name MLflow accepts (mlflow.utils.validation)


def context_tags() -> dict[str, str]:
    """The tags ``mlflow.start_run`` adds from its default context (user, entry point, source type); not
    the git context's, which reads the repository with GitPython."""
    import getpass

    try:
        user = getpass.getuser()
    except (KeyError, OSError):  # no login name and no passwd entry
        user = "unknown"
    return {"mlflow.user": user, "mlflow.source.name": sys.argv[0] if sys.argv and sys.argv[0] else "<console>",
            "mlflow.source.type": "LOCAL"}


def experiment_name(cfg: dict) -> str:
    name = str(cfg.get("experiment_name", "default"))
    if not name.strip() or len(name) > 500:
        raise ConfigError("experiment_name", name, "an MLflow experiment name: not blank, at most 500 characters")
    return name


def params(cfg: dict) -> dict[str, str]:
    """The flattened config as params (key[:250], str(value)[:500], ``store`` left out); a key MLflow
    would refuse (it then fails on the whole batch) is refused here."""
    out = {k[:250]: str(v)[:500] for k, v in flatten(cfg).items() if k != "store"}
    for key, value in out.items():
        norm = posixpath.normpath(key)
        if not _NAME.fullmatch(key) or norm != key or norm == "." or norm.startswith(("..", "/")):
            raise ConfigError(key, value, "a key MLflow takes as a param name: letters, digits, _ - . : / and "
                                          "spaces, a relative path without empty, '.' or '..' parts")
    return out


def check_installed() -> None:
    if importlib.util.find_spec("mlflow") is None:
        raise ConfigError("logger", "mlflow", "mlflow installed (pip install 'dribble-rl[tracking]')")


def tracking_uri(node: Any, folder: Path) -> str:
    """``logger.tracking_uri``, or a SQLite file in ``logger.dir`` or ``folder`` (the sweep's, or the job's)."""
    if node.get("tracking_uri"):
        return str(node["tracking_uri"])
    root = Path(node.get("dir") or folder).resolve()
    root.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{root / DB_NAME}"


def _tag(path: Path) -> str:
    """A job folder as a tag value a filter string can hold (no quotes to escape)."""
    return hashlib.sha256(str(Path(path).resolve()).encode()).hexdigest()[:24]


def _series(tables: list[pd.DataFrame], phase: str, now: int) -> list:
    """Metrics ``PHASE/MEASURE`` of each episode, averaged over the tables' runs, the episode as the step."""
    from mlflow.entities import Metric

    rows = [t[t["phase"] == phase] for t in tables]
    rows = [r for r in rows if len(r)]
    if not rows:
        return []
    mean = pd.concat(rows).groupby("episode", sort=True)[list(MEASURES)].mean()
    steps = mean.index.to_numpy().tolist()
    return [Metric(f"{phase}/{m}", float(v), now, int(s)) for m in MEASURES for s, v in zip(steps, mean[m].tolist())]


def _batches(items: list, size: int) -> Iterable[list]:
    for start in range(0, len(items), size):
        yield items[start:start + size]


class Tracker:
    """The client, the experiment and (in a sweep) the sweep's run of one collection."""

    def __init__(self, cfg: dict, folder: Path, sweep_dir: Path | None):
        check_installed()
        from mlflow import MlflowClient

        node = cfg.get("logger") or {}
        self.uri = tracking_uri(node, folder)
        self.client = MlflowClient(tracking_uri=self.uri)
        name = experiment_name(cfg)
        found = self.client.get_experiment_by_name(name)
        if found is None:
            location = None if node.get("tracking_uri") else (Path(node.get("dir") or folder).resolve() / ARTIFACTS).as_uri()
            self.experiment = self.client.create_experiment(name, artifact_location=location)
        elif found.lifecycle_stage != "active":
            raise ConfigError("experiment_name", name, f"an MLflow experiment not deleted at {self.uri} (restore it)")
        else:
            self.experiment = found.experiment_id
        self.context = context_tags()
        self.parent = self._sweep_run(Path(sweep_dir)) if sweep_dir else None

    def _find(self, key: str, value: str) -> list:
        return self.client.search_runs([self.experiment], filter_string=f"tags.`{key}` = '{value}'")

    def _sweep_run(self, sweep_dir: Path) -> str:
        found = self._find("dribble.sweep", _tag(sweep_dir))
        if found:
            return found[0].info.run_id
        run = self.client.create_run(self.experiment, run_name=sweep_dir.name,
                                     tags={**self.context, "dribble.sweep": _tag(sweep_dir)})
        return run.info.run_id

    def log_job(self, job_dir: Path, record: dict, cfg: dict, tables: list[pd.DataFrame]) -> bool:
        """The job's run (replacing one of an earlier attempt); False when a run of this very job is there."""
        from mlflow.entities import Param, RunTag

        job_dir = Path(job_dir)
        old = self._find("dribble.job", _tag(job_dir))
        if any(r.data.tags.get("dribble.key") == record.get("key") and r.info.status == "FINISHED" for r in old):
            return False
        for run in old:  # an earlier attempt of the job, or a different config in its folder
            self.client.delete_run(run.info.run_id)
        tags = {**self.context, "dribble.job": _tag(job_dir), "dribble.key": str(record.get("key")),
                "dribble.method": str(record.get("method", ""))}
        if self.parent:
            tags["mlflow.parentRunId"] = self.parent
        run_id = self.client.create_run(self.experiment, run_name=job_dir.name, tags=tags).info.run_id
        values = [Param(k, v) for k, v in params(cfg).items()]
        for batch in _batches(values, BATCH_PARAMS):
            self.client.log_batch(run_id, params=batch)
        now = int(time.time() * 1000)
        metrics = _series(tables, "train", now) + _series(tables, "test", now)
        for batch in _batches(metrics, BATCH_METRICS):
            self.client.log_batch(run_id, metrics=batch)
        for name in record.get("files") or {}:
            if (job_dir / name).is_file():
                self.client.log_artifact(run_id, str(job_dir / name), str(Path(name).parent) if "/" in name else None)
        self.client.log_batch(run_id, tags=[RunTag("dribble.seconds", f"{record.get('seconds', 0.0):.3f}")])
        self.client.set_terminated(run_id, "FINISHED")
        return True

    def end_sweep(self, failed: bool) -> None:
        if self.parent:
            self.client.set_terminated(self.parent, "FAILED" if failed else "FINISHED")


def log_sweep(sweep_dir: Path, jobs: list[tuple[Path, dict, dict]], failed: bool) -> str:
    """Every ok job of a collected sweep ``(folder, record, config)`` to MLflow (the first job's config says
    where); a line saying what was logged."""
    from .results import load_table

    if not jobs:
        return ""
    t0 = time.perf_counter()
    tracker = Tracker(jobs[0][2], sweep_dir, sweep_dir)
    logged = sum(tracker.log_job(d, record, cfg, [load_table(d / "episodes.parquet")]) for d, record, cfg in jobs)
    tracker.end_sweep(failed)
    return (f"mlflow: {logged} job runs logged, {len(jobs) - logged} already there, at {tracker.uri} "
            f"({time.perf_counter() - t0:.1f} s)")
