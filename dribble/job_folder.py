"""A job's folder: the result files it holds, whether they are a complete run of a job, and
clearing them before a job is redone.

``job.json`` is written last and removed first: it vouches for every other result file (size and
sha256), so a folder whose job was killed anywhere reads as incomplete.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from omegaconf import DictConfig

from .config import summarize
from .fingerprint import changes
from .results import file_digest, read_json
from .store import fingerprint, job_key


RESULT_FILES = ("job.json", "episodes.parquet", "learning_curve.png", "episodes.csv")  # episodes.csv: logger=csv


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
    if record.get("pruned_after_runs") is not None:  # a study's trial stopped early: not all its runs
        return None, f"its earlier run was a trial pruned after {record['pruned_after_runs']} runs"
    now = fingerprint(cfg)
    found = record.get("fingerprint", {}).get("digest") if isinstance(record.get("fingerprint"), dict) else None
    if found != now["digest"]:
        return None, f"its results were made by other code ({changes(record.get('fingerprint'), now)})"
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
