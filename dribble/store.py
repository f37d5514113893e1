"""The content-addressed store of trained runs, and the keys results are addressed by.

A run's key covers everything that changes its numbers (its plugins' configs, seed, run, the
version and the code fingerprint), so a stored run is reused only by a job that would train it
again bit for bit; each stored file's own header is checked against the slot it is found in.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from . import __version__
from .config import ConfigError, summarize
from .fingerprint import changes, code_fingerprint
from .identity import PLUGIN_KINDS, plugin_container
from .results import ResultFileError, atomic_write_bytes, atomic_write_text, load_policy

log = logging.getLogger("dribble")

# Keys that change how a job runs or what else it writes, never its numbers: a job done with
# other values of these is still complete (the fast and reference engines agree bit for bit).
NOT_IN_JOB_KEY = ("engine", "chunk", "store", "resume", "figures", "logger", "report", "collect")


def job_entries(cfg: DictConfig) -> list:
    """The registry entries of the plugins a job uses (its five, and ``evaluate.simulator``'s).

    An unknown name is left out: the job's own checks report it.
    """
    from . import registry

    names = [(kind, OmegaConf.select(cfg, f"{kind}.name")) for kind in PLUGIN_KINDS]
    names.append(("simulator", OmegaConf.select(cfg, "evaluate.simulator", default=None)))
    return [registry.get(kind, name) for kind, name in names if isinstance(name, str) and name in registry.names(kind)]


def fingerprint(cfg: DictConfig) -> dict:
    """The code fingerprint of a job (:mod:`dribble.fingerprint`): framework, its plugins, versions."""
    return code_fingerprint(job_entries(cfg))


def run_key(cfg: DictConfig, run: int) -> str:
    """Content address of one trained run: everything that changes its numbers, the code included."""
    blob = json.dumps({"version": __version__, "code": fingerprint(cfg)["digest"], "plugins": plugin_container(cfg),
                       "seed": cfg.seed, "run": run}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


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


def first_difference(a: Any, b: Any, prefix: str = "") -> tuple[str, Any, Any]:
    """The first dotted key where two nested configs differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if a.get(k, "<missing>") != b.get(k, "<missing>"):
                return first_difference(a.get(k, "<missing>"), b.get(k, "<missing>"), f"{prefix}.{k}" if prefix else str(k))
    return prefix or "config", a, b


def save_policy_file(path: Path, data: bytes, config_yaml: str) -> None:
    """A run's policy file, and the job's config as YAML beside it."""
    atomic_write_bytes(path, data)
    atomic_write_text(path.with_suffix(".yaml"), config_yaml)


STALE_TEMP_SECONDS = 600  # a write takes milliseconds: a temp file this old is a killed writer's


def remove_stale_temp(folder: Path, age: float = STALE_TEMP_SECONDS) -> None:
    """Remove the temp files (``results.atomic_writer``'s ``.NAME.*.tmp``) a killed write left in a store
    folder; younger ones may be another process's write under way, and stay."""
    import time

    now = time.time()
    for tmp in Path(folder).glob(".*.tmp"):
        try:
            if now - tmp.stat().st_mtime > age:
                tmp.unlink()
        except OSError:  # gone already, or not ours to remove
            pass


class RunStore:
    """The store folder (``store``) of one job's config: where its runs are looked up and kept."""

    def __init__(self, folder: Path, cfg: DictConfig):
        self.folder, self.cfg = Path(folder), cfg

    def check_writable(self) -> None:
        """The store must take this job's runs: found out now, not after the first run trained."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(dir=self.folder, prefix=".probe.", suffix=".tmp")
            os.close(fd)
            os.unlink(probe)
        except OSError as e:
            raise ConfigError("store", str(self.folder), f"a folder this process can write ({e.strerror or e})") from None

    def path(self, key: str, run: int) -> Path:
        return self.folder / key / f"run_{run}.npz"

    def save(self, key: str, run: int, data: bytes, config_yaml: str) -> None:
        remove_stale_temp(self.path(key, run).parent)
        save_policy_file(self.path(key, run), data, config_yaml)
        note = {"key": key, "fingerprint": fingerprint(self.cfg)}  # what made the config's latest run
        atomic_write_text(self.latest(run), json.dumps(note, sort_keys=True))

    def latest(self, run: int) -> Path:
        """The note of which code made the latest stored run ``run`` of this config, whatever the code: a
        key without the code fingerprint, so a run that is not reused can say what changed."""
        blob = json.dumps({"version": __version__, "plugins": plugin_container(self.cfg), "seed": self.cfg.seed,
                           "run": run}, sort_keys=True)
        return self.folder / "latest" / f"{hashlib.sha256(blob.encode()).hexdigest()[:20]}_run_{run}.json"

    def why_missing(self, key: str, run: int) -> str:
        """Why the store has no run ``run`` at ``key``: none of this config, or one made by other code."""
        try:
            note = json.loads(self.latest(run).read_text())
        except (OSError, ValueError):
            return f"the store has no run of this config and code, key {key}"
        if not isinstance(note, dict) or note.get("key") == key:
            return f"the store has no run of this config and code, key {key}"
        what = changes(note.get("fingerprint"), fingerprint(self.cfg))
        return f"the store's run of this config was made by other code ({what}), key {key}"

    def foreign(self, meta: dict, key: str, run: int) -> str | None:
        """Why a stored run's own header does not belong to the slot it was found in (None: it does)."""
        now = fingerprint(self.cfg)
        found = (meta.get("fingerprint") or {}).get("digest") if isinstance(meta.get("fingerprint"), dict) else None
        if meta.get("key") != key:
            return f"its header names key {meta.get('key')!r}, not {key!r}"
        if found != now["digest"]:
            return f"it was trained by other code ({changes(meta.get('fingerprint'), now)})"
        expected = json.loads(json.dumps(plugin_container(self.cfg), sort_keys=True))
        if meta.get("config") != expected:
            where, stored, wanted = first_difference(meta.get("config"), expected)
            return f"it was trained with {where}={stored!r}, not {wanted!r}"
        if meta.get("seed") != int(self.cfg.seed) or meta.get("run") != run:
            return f"it is run {meta.get('run')!r} of seed {meta.get('seed')!r}, not run {run} of seed {self.cfg.seed}"
        return None

    def lookup(self, key: str, run: int, learner) -> tuple[Path, np.ndarray] | None:
        """The stored run in slot ``key``/``run`` and its training statistics, loaded into ``learner``;
        None (with a warning saying why) for a run that is absent, unreadable or not this slot's."""
        path = self.path(key, run)
        if not path.exists():
            return None
        try:
            arrays, meta = load_policy(path)
        except ResultFileError as e:
            log.warning("ignoring a stored run that cannot be read: %s; retraining it", e)
            return None
        foreign = self.foreign(meta, key, run)
        if foreign is None and "train_stats" not in arrays:
            foreign = "it holds no training statistics"
        if foreign is None:
            try:
                learner.load_policy(arrays)
            except (ValueError, KeyError) as e:
                foreign = summarize(e)
        if foreign is not None:
            log.warning("ignoring the stored run %s: %s; retraining it", path, foreign)
            return None
        return path, arrays["train_stats"]
