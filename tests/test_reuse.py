"""Results are never silently stale, mixed or lost (issue #14).

A stored run or a complete job is reused only by the code and config that made it, and only while
its files are the ones its record vouches for; two commands never write one folder; a collection
that fails, fails the command; values that can only fail late are refused before any episode.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dribble import fingerprint
from dribble.collect import collect
from dribble.collect import main as collect_main
from dribble.config import ConfigError
from dribble.job import Job
from dribble.job_folder import check_complete, completed
from dribble.store import run_key
from dribble.results import load_policy, load_table, read_json, write_json
from test_faults import SLOW_SWEEP, sweep_command
from test_launchers import LAUNCHERS, launcher, run_sweep

SMALL = ["learner.episodes=20", "runs=2", "figures=false"]


def dribble(args: list[str], cwd: Path, env: dict | None = None, ok: bool = True) -> subprocess.CompletedProcess:
    out = subprocess.run([sys.executable, "-m", "dribble", *args], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                         capture_output=True, text=True, timeout=600)
    if ok:
        assert out.returncode == 0, out.stdout + out.stderr
    return out


# -- 1. the code is part of every key ------------------------------------------------------------------

BIASED_PLUGIN = '''
"""A q_init that favours the first action of every agent by BIAS: a constant a user may edit."""
from dataclasses import dataclass

import numpy as np

from dribble.config import PluginConfig
from dribble.interfaces import QInit
from dribble.registry import register

BIAS = 0.0


@dataclass
class BiasedConfig(PluginConfig):
    name: str = "biased"


@register("q_init", "biased", BiasedConfig)
class Biased(QInit):
    def initial(self, shape):
        w = np.zeros(shape)
        w[..., 0] = BIAS
        return w
'''


def install_plugin(root: Path, source: str) -> dict:
    """Package ``biased_plugin``, found only through its ``dribble.plugins`` entry point on PYTHONPATH."""
    (root / "biased_plugin").mkdir(parents=True, exist_ok=True)
    (root / "biased_plugin" / "__init__.py").write_text(source)
    info = root / "biased_plugin-0.1.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: biased-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[dribble.plugins]\nbiased = biased_plugin\n")
    return {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")]))}


@pytest.mark.slow
def test_a_code_change_retrains_stored_runs_and_redoes_complete_jobs(tmp_path):
    """Editing a plugin's constant (same version, same config) must not bring back the old numbers."""
    env = install_plugin(tmp_path / "site", BIASED_PLUGIN)
    args = ["q_init=biased", *SMALL, "evaluate.enabled=true", "evaluate.episodes=10", "evaluate.window=[1,10]",
            f"hydra.run.dir={tmp_path / 'job'}", f"store={tmp_path / 'store'}"]
    dribble(args, tmp_path, env)
    before = load_table(tmp_path / "job" / "episodes.parquet")
    again = dribble(args, tmp_path, env)
    assert "skipped" in again.stdout + again.stderr  # unchanged code: the complete job is reused

    install_plugin(tmp_path / "site", BIASED_PLUGIN.replace("BIAS = 0.0", "BIAS = 5.0"))
    out = dribble(args, tmp_path, env)
    log = out.stdout + out.stderr
    assert "is redone: its results were made by other code (biased_plugin edited)" in log
    assert log.count("training (the store's run of this config was made by other code (biased_plugin edited)") == 2
    assert "reusing the stored run" not in log
    after = load_table(tmp_path / "job" / "episodes.parquet")
    fresh = tmp_path / "fresh"
    dribble([a for a in args if not a.startswith(("hydra.run.dir", "store"))] + [f"hydra.run.dir={fresh}",
                                                                                 "store=null"], tmp_path, env)
    pd.testing.assert_frame_equal(after, load_table(fresh / "episodes.parquet"))  # train and test rows: new code
    assert not after.equals(before)
    record = read_json(tmp_path / "job" / "job.json")
    _, meta = load_policy(tmp_path / "job" / "policies" / "run_0.npz")
    assert record["fingerprint"] == meta["fingerprint"]
    assert "biased_plugin" in record["fingerprint"]["sources"]
    assert {v.split()[0] for v in record["fingerprint"]["versions"]} >= {"numba", "numpy"}


def test_the_fingerprint_follows_every_module_imported_and_local_import(tmp_path, monkeypatch):
    (tmp_path / "fp_pkg" / "sub").mkdir(parents=True)
    (tmp_path / "fp_pkg" / "__init__.py").write_text("import fp_helper\nimport numpy\n\n\ndef later():\n"
                                                     "    from .sub import consts\n    import scipy\n")
    (tmp_path / "fp_pkg" / "sub" / "__init__.py").write_text("")
    (tmp_path / "fp_pkg" / "sub" / "consts.py").write_text("C = 1\n")
    (tmp_path / "fp_pkg" / "sub" / "unused.py").write_text("U = 1\n")  # nothing imports it
    (tmp_path / "fp_helper.py").write_text("H = 1\n")  # a project-local module outside the package
    monkeypatch.syspath_prepend(str(tmp_path))

    def fp():
        fingerprint.clear_cache()
        return fingerprint.modules_fingerprint(frozenset({"fp_pkg"}), frozenset({"fp_pkg"}))

    first = fp()
    assert set(first["sources"]) == {"fp_pkg", "fp_pkg.sub", "fp_pkg.sub.consts", "fp_helper"}
    assert any(v.startswith("numpy ") for v in first["versions"]) and first["python"] == sys.version.split()[0]
    assert not any(v.startswith("scipy ") for v in first["versions"])  # imported inside a function: optional
    (tmp_path / "fp_pkg" / "sub" / "unused.py").write_text("U = 2\n")
    (tmp_path / "fp_pkg" / "sub" / "new.py").write_text("N = 1\n")
    assert fp()["digest"] == first["digest"]  # modules the code never imports do not count
    for path, module in (("fp_pkg/sub/consts.py", "fp_pkg.sub.consts"), ("fp_helper.py", "fp_helper")):
        (tmp_path / path).write_text("X = 2\n")
        now = fp()
        assert now["digest"] != first["digest"], path
        assert fingerprint.changes(first, now) == f"{module} edited"
        first = now
    fingerprint.clear_cache()


def test_optional_libraries_and_unused_modules_are_not_in_a_jobs_fingerprint(compose_config):
    """Installing gymnasium (or mlflow, scipy, tensorboard) retrains nothing; an edit to the model would."""
    from dribble.store import fingerprint as job_fingerprint

    fp = job_fingerprint(compose_config(*SMALL))
    libraries = {v.split()[0] for v in fp["versions"]}
    assert libraries >= {"numba", "numpy", "pymunk", "pandas"}
    assert not libraries & {"gymnasium", "pettingzoo", "mlflow-skinny", "mlflow", "scipy", "tensorboard", "optuna"}
    assert "dribble_plugins.simulators.model" in fp["sources"] and "dribble.adapters" not in fp["sources"]
    edited = {**fp, "sources": {**fp["sources"], "dribble_plugins.simulators.model": "0" * 16}}
    upgraded = {**fp, "versions": [v if not v.startswith("numba ") else "numba 0.1.0" for v in fp["versions"]]}
    assert fingerprint.changes(edited, fp) == "dribble_plugins.simulators.model edited"
    assert fingerprint.changes(upgraded, fp).startswith("numba 0.1.0 -> ")


def test_a_jobs_keys_cover_the_built_in_plugins_source(compose_config):
    from dribble import registry

    cfg = compose_config(*SMALL)
    fp = fingerprint.code_fingerprint(registry.get(k, cfg[k].name) for k in ("simulator", "learner"))
    assert set(fp["sources"]) >= {"dribble", "dribble_plugins"}
    names = [n for n, _ in fingerprint.source_files("dribble_plugins")]
    assert {"simulators/model.py", "learners/decentralized/kernel.py", "learners/decentralized/spec.py"} <= set(names)


def test_keys_change_with_the_code(compose_config, monkeypatch):
    from dribble import store

    cfg = compose_config(*SMALL)
    key, jkey = run_key(cfg, 0), store.job_key(cfg)
    monkeypatch.setattr(store, "fingerprint", lambda cfg: {"digest": "another-code"})
    assert run_key(cfg, 0) != key and store.job_key(cfg) != jkey


# -- 2. the kernel cache hashes every module it compiles in ------------------------------------------------

def test_the_kernel_cache_digest_covers_the_whole_plugin_package(tmp_path, monkeypatch):
    from dribble_plugins import kernel_cache

    package = Path(kernel_cache.__file__).parent
    copy = tmp_path / "kernel_copy"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.syspath_prepend(str(tmp_path))
    kernel = str(copy / "learners" / "decentralized" / "kernel.py")
    digest = kernel_cache.kernel_digest(kernel)
    spec = copy / "learners" / "decentralized" / "spec.py"
    spec.write_text(spec.read_text().replace("RL, SOURCE, ALIGN = 0, 1, 2", "RL, SOURCE, ALIGN = 0, 2, 1"))
    assert kernel_cache.kernel_digest(kernel) != digest  # the kernel compiles these constants in
    changed = kernel_cache.kernel_digest(kernel)
    (copy / "learners" / "new_module.py").write_text("X = 1\n")
    assert kernel_cache.kernel_digest(kernel) != changed  # a new module cannot be forgotten


def test_the_kernel_cache_digest_covers_the_packages_of_the_records_compiled_in(tmp_path, monkeypatch):
    """A third-party record brings its overloads into the kernel: its package counts, nested or not."""
    import importlib

    from numba import typeof

    from dribble_plugins import kernel_cache
    from dribble_plugins.learners.decentralized import kernel

    package = tmp_path / "third_party_records"
    package.mkdir()
    (package / "__init__.py").write_text("from typing import NamedTuple\n\n\nclass Spec(NamedTuple):\n    x: float\n")
    (package / "helpers.py").write_text("Y = 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    Spec = importlib.import_module("third_party_records").Spec
    nested = typeof((1.0, Spec(1.0)))  # e.g. a learner's record holding a transfer's
    assert kernel_cache.record_classes([nested]) == {Spec}
    assert package.resolve() in kernel_cache.compiled_packages(kernel.__file__, [nested])
    own = kernel_cache.kernel_digest(kernel.__file__)
    digest = kernel_cache.kernel_digest(kernel.__file__, [nested])
    assert digest != own
    (package / "helpers.py").write_text("Y = 2.0\n")  # any module of the package, not only the record's
    assert kernel_cache.kernel_digest(kernel.__file__, [nested]) not in (digest, own)
    assert kernel_cache.kernel_digest(kernel.__file__) == own  # the built-in records' kernels stay cached


# -- 3. a stored run must be the run of the slot it is found in -------------------------------------------------

@pytest.mark.faults
def test_a_foreign_store_entry_is_refused_and_retrained(compose_config, tmp_path, caplog):
    store = tmp_path / "store"
    low = compose_config(*SMALL, "simulator.noise=0.05", f"store={store}")
    high = compose_config(*SMALL, "simulator.noise=0.1", f"store={store}")
    Job(low, tmp_path / "low").run()
    expected = load_table(tmp_path / "low" / "episodes.parquet")
    Job(high, tmp_path / "high").run()
    for run in (0, 1):  # the noise=0.1 runs copied into the noise=0.05 slots
        shutil.copyfile(store / run_key(high, run) / f"run_{run}.npz", store / run_key(low, run) / f"run_{run}.npz")
    caplog.set_level("INFO", logger="dribble")
    Job(low, tmp_path / "again").run()
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 2 and all("ignoring the stored run" in w and "retraining it" in w for w in warnings)
    assert str(store / run_key(low, 0) / "run_0.npz") in warnings[0]
    assert "its header names key" in warnings[0]
    pd.testing.assert_frame_equal(load_table(tmp_path / "again" / "episodes.parquet"), expected)
    _, meta = load_policy(store / run_key(low, 0) / "run_0.npz")  # the slot holds its own run again
    assert meta["config"]["simulator"]["noise"] == 0.05


@pytest.mark.faults
def test_a_killed_writes_temp_files_in_the_store_are_removed_by_the_next_save(compose_config, tmp_path):
    store = tmp_path / "store"
    cfg = compose_config(*SMALL, f"store={store}", "resume=false")
    slot = store / run_key(cfg, 0)
    slot.mkdir(parents=True)
    stale, fresh = slot / ".run_0.npz.abc123.tmp", slot / ".run_0.yaml.def456.tmp"
    for f in (stale, fresh):
        f.write_bytes(b"half a write")
    old = time.time() - 3600
    os.utime(stale, (old, old))  # killed an hour ago; the fresh one may be a write under way
    Job(cfg, tmp_path / "job").run()
    assert not stale.exists() and fresh.exists()
    assert (slot / "run_0.npz").is_file()


def test_a_stored_run_whose_config_differs_from_its_key_is_refused(compose_config, tmp_path, caplog):
    """A file whose header claims the slot's key but holds another config (edited by hand)."""
    from dribble.results import save_policy

    store = tmp_path / "store"
    cfg = compose_config(*SMALL, f"store={store}")
    Job(cfg, tmp_path / "a").run()
    path = store / run_key(cfg, 0) / "run_0.npz"
    arrays, meta = load_policy(path)
    meta["config"]["simulator"]["noise"] = 0.1
    save_policy(path, arrays, {k: v for k, v in meta.items() if k not in ("kind", "schema_version", "arrays")})
    caplog.set_level("INFO", logger="dribble")
    Job(cfg, tmp_path / "b").run()
    assert any("trained with simulator.noise=0.1, not 0.05" in r.getMessage() and str(path) in r.getMessage()
               for r in caplog.records)


# -- 4. resume verifies every file of a complete job -----------------------------------------------------------

@pytest.fixture
def done_job(compose_config, tmp_path):
    cfg = compose_config(*SMALL, "store=null")
    Job(cfg, tmp_path).run()
    return cfg, tmp_path


@pytest.mark.faults
@pytest.mark.parametrize("name", ["episodes.parquet", "policies/run_0.npz", "policies/run_1.yaml"])
@pytest.mark.parametrize("damage", ["truncate", "flip"])
def test_a_complete_job_with_a_damaged_file_is_redone(done_job, name, damage):
    cfg, job_dir = done_job
    assert completed(cfg, job_dir) is not None
    path = job_dir / name
    data = bytearray(path.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    else:  # same size, one byte changed
        data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    record, why = check_complete(cfg, job_dir)
    assert record is None and str(path) in why and "is not the file job.json recorded" in why


def test_a_job_record_keeps_each_files_size_and_checksum(done_job):
    import hashlib

    _, job_dir = done_job
    record = read_json(job_dir / "job.json")
    assert sorted(record["files"]) == ["episodes.parquet", "policies/run_0.npz", "policies/run_0.yaml",
                                       "policies/run_1.npz", "policies/run_1.yaml"]
    for name, entry in record["files"].items():
        data = (job_dir / name).read_bytes()
        assert entry == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def test_an_older_record_without_checksums_is_redone(done_job):
    cfg, job_dir = done_job
    record = read_json(job_dir / "job.json")
    del record["files"]
    write_json(job_dir / "job.json", record)
    assert check_complete(cfg, job_dir) == (None, f"{job_dir / 'job.json'} lists no files to verify")


# -- 5. one writer per folder; collection checks every job against its record ------------------------------------

@pytest.mark.faults
@pytest.mark.slow
def test_a_second_single_job_into_a_running_jobs_folder_stops_and_changes_nothing(tmp_path):
    folder = tmp_path / "job"
    first = subprocess.Popen([sys.executable, "-m", "dribble", "runs=3", "store=null", f"hydra.run.dir={folder}"],
                             cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    lock = folder / ".dribble.lock"
    deadline = time.monotonic() + 120
    while not (lock.exists() and lock.read_text().strip() == str(first.pid)) and time.monotonic() < deadline:
        time.sleep(0.05)  # the first holds the folder (from before Hydra writes into it)
    assert first.poll() is None, "the first job ended before the second started: make it longer"
    second = dribble(["runs=1", "learner.episodes=10", "store=null", f"hydra.run.dir={folder}"], tmp_path, ok=False)
    assert first.poll() is None, "the first job ended while the second ran: make it longer"
    assert second.returncode == 1
    assert second.stderr.strip().splitlines()[-1].startswith(f"dribble: error: job folder {folder} is in use by "
                                                             f"another dribble process (PID {first.pid})")
    assert first.wait(timeout=300) == 0
    assert (folder / ".hydra" / "overrides.yaml").read_text().split() == ["-", "runs=3", "-", "store=null"]
    log = (folder / "app.log").read_text()  # Hydra names a single run's log after the task: app.log
    assert "runs 0..2" in log and "learner.episodes=10" not in log and "run 0 (runs 0..0)" not in log
    assert read_json(folder / "job.json")["status"] == "ok"


@pytest.mark.faults
@pytest.mark.slow
def test_racing_sweeps_never_mix_or_lose_a_jobs_rows(tmp_path):
    """Two sweeps into one folder, a fraction of a second apart: one runs, the other fails at once."""
    rounds, failures = 4, 0
    for i in range(rounds):
        sweep = tmp_path / f"race{i}" / "sweep"
        sweep.parent.mkdir()
        procs = []
        for order in ("11,12", "12,11"):
            command = [sys.executable, "-m", "dribble", "-m", f"seed={order}", "learner.episodes=20", "runs=2",
                       "store=null", "figures=false", f"hydra.sweep.dir={sweep}"]
            procs.append(subprocess.Popen(command, cwd=sweep.parent, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True))
            time.sleep(0.1 * i)
        outs = [(p.wait(timeout=600), *p.communicate()) for p in procs]
        assert any(rc == 0 for rc, _, _ in outs), outs
        for rc, _, err in outs:
            if rc != 0:
                failures += 1
                assert rc == 1
                lines = [line for line in err.splitlines() if line.strip()]
                assert lines[-1].startswith(f"dribble: error: sweep folder {sweep} is in use by another dribble "
                                            "process (PID "), err
        table = load_table(sweep / "episodes.parquet")
        per_job = table.groupby("job")["seed"].agg(["nunique", "first", "size"])
        assert (per_job["nunique"] == 1).all() and (per_job["size"] == 2 * 20).all()
        assert sorted(per_job["first"]) == [11, 12]  # each seed exactly once
        for job, row in per_job.iterrows():
            assert read_json(sweep / str(job) / "job.json")["job"] == job
    assert failures >= 1  # the lock was exercised, not only sweeps that happened not to overlap


@pytest.mark.faults
def test_a_locked_folder_fails_at_once_naming_it_and_the_holder(tmp_path):
    from dribble.locks import LockedError, acquire, locked, release

    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from dribble.locks import acquire; "
                               f"acquire({str(tmp_path)!r}); print('locked', flush=True); time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(LockedError, match=rf"^folder {tmp_path} is in use by another dribble process "
                                              rf"\(PID {holder.pid}\)"):
            acquire(tmp_path)
    finally:
        holder.kill()
        holder.wait()
    with locked(tmp_path):  # released when its holder ended
        pass
    release(acquire(tmp_path))


def test_collect_refuses_a_table_that_is_not_its_records(done_job, tmp_path_factory):
    """A job folder whose table and job.json come from two different writers is failed, not collected."""
    cfg, job_dir = done_job
    sweep = tmp_path_factory.mktemp("sweep")
    shutil.copytree(job_dir, sweep / "0")
    shutil.copytree(job_dir, sweep / "1")
    record = read_json(sweep / "1" / "job.json")
    record["rows"] += 1
    del record["files"]  # so the row count alone decides
    write_json(sweep / "1" / "job.json", record)
    summary = collect(sweep, figures=False)
    assert summary["ok"] == 1 and "has 40 rows" in summary["failed"][0] and "recorded 41" in summary["failed"][0]
    assert set(load_table(sweep / "episodes.parquet")["job"]) == {0}
    record["job"] = 1
    write_json(sweep / "0" / "job.json", {**read_json(sweep / "0" / "job.json"), "job": 1})
    summary = collect(sweep, figures=False)
    assert summary["ok"] == 0 and "is the record of job 1, not of job 0" in summary["failed"][0]


# -- 6. dribble-collect touches only sweep folders and its own files ---------------------------------------------

@pytest.mark.faults
def test_a_sweep_whose_collection_never_started_is_an_error():
    from dribble.collect import check_collected

    state = {"collecting": "/x/sweep"}  # the callback raised before collect() (Hydra only warns)
    check_collected(state)
    assert state["error"].startswith("the sweep in /x/sweep was not collected") and "dribble-collect /x/sweep" in state["error"]
    done = {"collecting": "/x/sweep", "sweep_dir": "/x/sweep", "failed": []}
    check_collected(done)
    assert "error" not in done
    failed = {"collecting": "/x/sweep", "error": "collecting /x/sweep failed: disk full"}
    check_collected(failed)
    assert failed["error"] == "collecting /x/sweep failed: disk full"  # its own error is kept


def test_collect_refuses_a_job_folder_and_deletes_nothing(done_job, capsys):
    _, job_dir = done_job
    before = sorted(p.name for p in job_dir.rglob("*"))
    assert collect_main([str(job_dir), "--no-figures"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"dribble-collect: error: {job_dir} is not a sweep folder (expected its multirun.yaml or "
                   "numbered job folders, and no job.json of its own)"]
    assert sorted(p.name for p in job_dir.rglob("*")) == before


@pytest.mark.faults
def test_collect_refuses_a_sweep_folder_a_running_sweep_holds(done_job, tmp_path_factory, capsys):
    """A sweep holds its folder's lock until its own collection is written: dribble-collect meanwhile
    refuses in one line and writes nothing, then collects once the lock is free."""
    from dribble.locks import acquire, release

    _, job_dir = done_job
    sweep = tmp_path_factory.mktemp("sweep")
    shutil.copytree(job_dir, sweep / "0")
    fd = acquire(sweep, "sweep folder")  # as CollectCallback.on_multirun_start does
    try:
        assert collect_main([str(sweep), "--no-figures"]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"dribble-collect: error: sweep folder {sweep} is in use by "
                                                   f"another dribble process (PID {os.getpid()})")
        assert not (sweep / "episodes.parquet").exists() and not (sweep / "summary.md").exists()
    finally:
        release(fd)
    assert collect_main([str(sweep), "--no-figures"]) == 0
    assert (sweep / "episodes.parquet").exists()


@pytest.mark.faults
def test_collect_never_replaces_a_table_it_did_not_write(done_job, tmp_path_factory, capsys):
    _, job_dir = done_job
    sweep = tmp_path_factory.mktemp("sweep")
    shutil.copytree(job_dir, sweep / "0")
    shutil.copyfile(job_dir / "episodes.parquet", sweep / "episodes.parquet")  # a user's own table
    data = (sweep / "episodes.parquet").read_bytes()
    assert collect_main([str(sweep), "--no-figures"]) == 1
    assert "refusing to replace a file a collection did not write" in capsys.readouterr().err
    assert (sweep / "episodes.parquet").read_bytes() == data
    (sweep / "episodes.parquet").unlink()
    assert collect_main([str(sweep), "--no-figures"]) == 0
    assert collect_main([str(sweep), "--no-figures"]) == 0  # its own table is replaced


# -- 7. a failed collection fails the command ------------------------------------------------------------------------

DISK_FULL = '''
"""Test stand-in for a full disk: fsync of a temporary file for DRIBBLE_TEST_DISK_FULL fails with ENOSPC."""
import errno, os

_fsync, _name = os.fsync, os.environ.get("DRIBBLE_TEST_DISK_FULL", "")


def fsync(fd):
    if _name and os.path.basename(os.readlink(f"/proc/self/fd/{fd}")).startswith(f".{_name}."):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return _fsync(fd)


os.fsync = fsync
'''


@pytest.mark.faults
@pytest.mark.slow
@pytest.mark.parametrize("name", ["summary.md", "episodes.csv", "fig2_dl.pdf"])
def test_a_full_disk_during_collection_fails_the_command_naming_the_file(tmp_path, name):
    (tmp_path / "inject").mkdir()
    (tmp_path / "inject" / "sitecustomize.py").write_text(DISK_FULL)
    env = {**os.environ, "DRIBBLE_TEST_DISK_FULL": name,
           "PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path / "inject"), os.environ.get("PYTHONPATH")]))}
    sweep = tmp_path / "sweep"
    figures = "figures=true" if name.endswith(".pdf") else "figures=false"
    out = dribble(["-m", "q_init=zeros", "learner.episodes=20", "runs=2", "store=null", "experiment_name=exp1_dl",
                   f"hydra.sweep.dir={sweep}", figures, "collect.csv=true"], tmp_path, env, ok=False)
    assert out.returncode == 1, out.stdout + out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert last == f"dribble: error: collecting {sweep} failed: No space left on device: {sweep / name}"
    assert not (sweep / name).exists() and not list(sweep.glob(f".{name}.*"))  # no truncated file


@pytest.mark.faults
@pytest.mark.slow
def test_a_sweep_folder_that_cannot_be_locked_stops_the_sweep_in_one_line(tmp_path):
    (tmp_path / "a_file").write_text("")  # no folder can be made under a file (root may write anywhere else)
    sweep = tmp_path / "a_file" / "sweep"
    out = dribble(["-m", "learner.episodes=3", "runs=1", "store=null", f"hydra.sweep.dir={sweep}"], tmp_path, ok=False)
    assert out.returncode == 1
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith(f"dribble: error: hydra.sweep.dir='{sweep}': expected a folder this process can create "
                           "and lock"), out.stderr[-2000:]
    assert "job 0" not in out.stdout + out.stderr  # no job ran unlocked


# -- 8. values that could only fail late fail first --------------------------------------------------------------------

@pytest.mark.parametrize("overrides, key", [
    (["seed=9223372036854775808"], "seed"),
    (["evaluate.enabled=true", "evaluate.simulator=nosuch"], "evaluate.simulator"),
    (["learner.episodes=1000000000"], "learner.episodes"),
    (["learner.actions.vx.n=1000000"], "learner.actions.vx.n"),  # tables allocated lazily, too big to fill
    (["learner.actions.vx.n=100000000"], "learner.actions.vx.n"),  # tables that cannot even be allocated
])
def test_sizes_and_values_that_fail_late_are_refused_before_any_episode(compose_config, tmp_path, monkeypatch,
                                                                         overrides, key):
    import dribble.runner

    def no_training(*args, **kwargs):
        raise AssertionError("an episode ran")

    monkeypatch.setattr(dribble.runner, "train", no_training)
    cfg = compose_config("runs=5", "figures=false", "store=null", *overrides)
    with pytest.raises(ConfigError) as e:
        Job(cfg, tmp_path).run()
    assert e.value.key == key and "\n" not in str(e.value)
    assert not list(tmp_path.iterdir())


def test_a_store_that_cannot_be_written_is_refused_before_any_episode(compose_config, tmp_path):
    (tmp_path / "a_file").write_text("")
    cfg = compose_config(*SMALL, f"store={tmp_path / 'a_file' / 'store'}")
    with pytest.raises(ConfigError, match=r"^store='.*/a_file/store': expected a folder this process can write"):
        Job(cfg, tmp_path / "job")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_store_is_refused_before_any_episode(compose_config, tmp_path):
    store = tmp_path / "store"
    store.mkdir()
    store.chmod(0o555)
    try:
        with pytest.raises(ConfigError, match="expected a folder this process can write"):
            Job(compose_config(*SMALL, f"store={store}"), tmp_path / "job")
    finally:
        store.chmod(0o755)


# -- 9. signals stop the sweep and its workers -------------------------------------------------------------------------

def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = {int(c) for c in (task / "children").read_text().split()}
            except OSError:
                continue
            todo += sorted(kids - found)
            found |= kids
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait_for_a_running_job(sweep: Path, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if any(sweep.glob("[0-9]*/policies/run_*.npz")):
            return
        time.sleep(0.05)
    raise AssertionError("no job started")


@pytest.mark.faults
@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher("joblib")])
def test_sigterm_to_a_joblib_sweep_stops_its_workers(tmp_path, name):
    sweep = tmp_path / "sweep"
    proc = subprocess.Popen(sweep_command(sweep, SLOW_SWEEP + LAUNCHERS[name] + ["store=null"]), cwd=tmp_path,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        _wait_for_a_running_job(sweep, proc)
        workers = _descendants(proc.pid)
        assert workers
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode != 0
        assert err.strip().splitlines()[-1] == "dribble: interrupted; rerun the same command to resume"
        deadline = time.monotonic() + 10
        while any(_alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [p for p in workers if _alive(p)], "workers outlived the sweep"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.faults
@pytest.mark.slow
def test_ctrl_c_prints_one_line(tmp_path):
    sweep = tmp_path / "sweep"
    longer = [a for a in SLOW_SWEEP if not a.startswith("runs=")] + ["runs=10"]  # still running when Ctrl-C comes
    proc = subprocess.Popen(sweep_command(sweep, longer + ["store=null"]), cwd=tmp_path, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait_for_a_running_job(sweep, proc)
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C goes to the whole process group
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 130
        assert "Traceback" not in out + err
        assert err.strip().splitlines()[-1] == "dribble: interrupted; rerun the same command to resume"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.faults
@pytest.mark.slow
@pytest.mark.parametrize("parent", ["ignores", "blocks"])
def test_ctrl_c_stops_a_sweep_whose_parent_ignored_or_blocked_it(tmp_path, parent):
    """A disposition or a signal mask is inherited: dribble is still stopped by Ctrl-C."""
    def inherit():
        if parent == "ignores":
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        else:
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})

    sweep = tmp_path / "sweep"
    longer = [a for a in SLOW_SWEEP if not a.startswith("runs=")] + ["runs=10"]
    proc = subprocess.Popen(sweep_command(sweep, longer + ["store=null"]), cwd=tmp_path, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=inherit)
    try:
        _wait_for_a_running_job(sweep, proc)
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err[-2000:]
        assert err.strip().splitlines()[-1] == "dribble: interrupted; rerun the same command to resume"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


# -- 10. one line, naming the file ---------------------------------------------------------------------------------------

def test_replay_of_a_missing_file_says_no_such_file(tmp_path, capsys):
    from dribble.replay import main as replay_main

    assert replay_main([str(tmp_path / "nope.npz")]) == 1
    assert capsys.readouterr().err == f"dribble-replay: error: {tmp_path / 'nope.npz'}: no such file\n"


@pytest.mark.parametrize("text", ["[]", "{not json", "\"ok\""])
def test_collect_of_a_malformed_job_record_is_one_line(done_job, tmp_path_factory, capsys, text):
    _, job_dir = done_job
    sweep = tmp_path_factory.mktemp("sweep")
    shutil.copytree(job_dir, sweep / "0")
    (sweep / "0" / "job.json").write_text(text)
    assert collect_main([str(sweep), "--no-figures"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"  failed or unfinished: 0: failed: unreadable {sweep / '0' / 'job.json'}")


def test_collect_into_a_folder_it_cannot_write_is_one_line(done_job, tmp_path_factory, capsys, monkeypatch):
    import errno

    from dribble import results

    _, job_dir = done_job
    sweep = tmp_path_factory.mktemp("sweep")
    shutil.copytree(job_dir, sweep / "0")

    def read_only(dir=None, **kwargs):  # what mkstemp raises in a read-only folder (root is never refused)
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), dir)

    monkeypatch.setattr(results.tempfile, "mkstemp", read_only)
    assert collect_main([str(sweep), "--no-figures"]) == 1
    # the first file a collection writes: its manifest, saying it is writing
    assert capsys.readouterr().err == f"dribble-collect: error: Permission denied: {sweep / 'collection.json'}\n"
