"""Sweeps that survive faults: a killed sweep resumes to the same table, a failing job is recorded.

A job's ``job.json`` is written last and removed first when the job starts, so only a finished
job reads as complete; re-running the same command into the same ``hydra.sweep.dir`` skips the
complete jobs and redoes the others from a clean folder (dribble.job_folder.completed, clear_results).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from dribble.job import Job
from dribble.job_folder import completed
from dribble.store import job_key
from dribble.results import load_table, read_json, write_json
from test_launchers import LAUNCHERS, PROGRESS, launcher, run_sweep

# The step-by-step engine is slow enough (about 10 ms an episode) to be killed in the middle of a job.
SLOW_SWEEP = ["q_init=zeros,optimistic", "learner.episodes=100", "runs=3", "engine=reference"]


def sweep_command(sweep_dir: Path, args: list[str]) -> list[str]:
    return [sys.executable, "-m", "dribble", "-m", *args, f"hydra.sweep.dir={sweep_dir}", "figures=false"]


def kill_in_the_middle_of_a_job(command: list[str], sweep_dir: Path, need_complete: bool) -> None:
    """Start the sweep, wait until a job has a policy but no job.json, then SIGKILL its process group."""
    proc = subprocess.Popen(command, cwd=sweep_dir.parent, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            jobs = [d for d in sweep_dir.glob("[0-9]*") if d.is_dir()]
            running = [d for d in jobs if any(d.glob("policies/run_*.npz")) and not (d / "job.json").exists()]
            if running and (not need_complete or any((d / "job.json").exists() for d in jobs)):
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep ended before it could be killed in the middle of a job"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


@pytest.mark.faults
@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher("basic"), launcher("joblib")])
def test_a_killed_sweep_resumes_to_the_table_of_an_uninterrupted_one(tmp_path, name):
    args = SLOW_SWEEP + LAUNCHERS[name] + [f"store={tmp_path / 'store'}", PROGRESS]
    resumed = tmp_path / "resumed" / "sweep"
    resumed.parent.mkdir()
    kill_in_the_middle_of_a_job(sweep_command(resumed, args), resumed, need_complete=name == "basic")

    before = {d.name: read_json(d / "job.json") for d in resumed.glob("[0-9]*") if (d / "job.json").exists()}
    assert len(before) < 2 and not (resumed / "episodes.parquet").exists()
    out = subprocess.run(sweep_command(resumed, args), cwd=resumed.parent, capture_output=True, text=True,
                         timeout=600, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stdout + out.stderr

    for job, record in before.items():  # complete jobs are skipped, their record untouched
        assert read_json(resumed / job / "job.json") == record
        assert f"job {job}: skipped (complete)" in out.stdout + out.stderr
    for job in ("0", "1"):  # the redone job holds exactly its own files, no leftovers of the killed run
        files = sorted(p.relative_to(resumed / job).as_posix() for p in (resumed / job).rglob("*")
                       if p.is_file() and ".hydra" not in p.parts and p.name != ".dribble.lock")
        assert files == ["app.log", "episodes.parquet", "job.json", "policies/run_0.npz", "policies/run_0.yaml",
                         "policies/run_1.npz", "policies/run_1.yaml", "policies/run_2.npz", "policies/run_2.yaml"]

    uninterrupted = tmp_path / "uninterrupted" / "sweep"
    uninterrupted.parent.mkdir()
    run_sweep(uninterrupted, SLOW_SWEEP)  # from scratch: no store
    pd.testing.assert_frame_equal(load_table(resumed / "episodes.parquet"), load_table(uninterrupted / "episodes.parquet"))


@pytest.mark.faults
@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher("basic"), launcher("joblib")])
def test_a_failing_job_is_recorded_and_named_and_the_others_are_collected(tmp_path, name):
    """A job that fails as it starts (its policy file is missing: checked by the job, not by the sweep's
    first check of every config) is recorded; the others run and are collected."""
    sweep_dir = tmp_path / "sweep"
    missing = tmp_path / "no_such_policy.npz"
    out = run_sweep(sweep_dir, [f"evaluate.policy=null,{missing}", "evaluate.enabled=true", "evaluate.episodes=5",
                                "evaluate.window=[1,5]", "learner.episodes=40", "runs=2", *LAUNCHERS[name], PROGRESS],
                    ok=False)
    assert out.returncode == 1, out.stdout + out.stderr
    error = (f"evaluate.policy='{missing}': expected a policy file (policies/run_R.npz of a job, or one written by "
             "dribble-import); there is no such file")
    assert f"dribble: failed jobs:\n  1: failed: {error}" in out.stderr
    if name == "basic":
        assert f"job 1: failed: {error} | sweep: 2 done, 1 failed, 0 remaining" in out.stdout + out.stderr

    record = read_json(sweep_dir / "1" / "job.json")
    assert record["status"] == "failed" and record["error"] == error
    assert f"evaluate.policy={missing}" in record["overrides"]
    jobs = pd.read_csv(sweep_dir / "jobs.csv")
    assert jobs["status"].tolist() == ["ok", "failed"]
    assert jobs.loc[1, "error"] == record["error"]
    episodes = load_table(sweep_dir / "episodes.parquet")
    assert set(episodes["job"]) == {0} and (episodes["phase"] == "train").sum() == 2 * 40


FAILING_PLUGIN = '''
"""A q_init that raises once its job starts: a fault injected from outside dribble."""
from dataclasses import dataclass

from dribble.config import PluginConfig
from dribble.interfaces import QInit
from dribble.registry import register


@dataclass
class FailingConfig(PluginConfig):
    name: str = "failing"


@register("q_init", "failing", FailingConfig)
class Failing(QInit):
    def initial(self, shape):
        raise RuntimeError("injected failure")
'''


def install_failing_plugin(root: Path) -> dict:
    """A plugin package found only through its ``dribble.plugins`` entry point on PYTHONPATH."""
    (root / "failing_plugin").mkdir(parents=True)
    (root / "failing_plugin" / "__init__.py").write_text(FAILING_PLUGIN)
    info = root / "failing_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: failing-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[dribble.plugins]\nfailing = failing_plugin\n")
    return {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")]))}


@pytest.mark.faults
@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher("joblib"), launcher("submitit_local")])
def test_a_plugin_that_raises_in_a_worker_fails_its_job_only(tmp_path, name):
    """The worker found the plugin by its entry point (the error is the plugin's, not "unknown q_init")."""
    env = install_failing_plugin(tmp_path / "site")
    sweep_dir = tmp_path / "sweep"
    out = run_sweep(sweep_dir, ["q_init=zeros,failing", "learner.episodes=40", "runs=2", *LAUNCHERS[name]],
                    env=env, ok=False)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "1: failed: RuntimeError: injected failure" in out.stderr
    record = read_json(sweep_dir / "1" / "job.json")
    assert record["error"] == "RuntimeError: injected failure"
    assert 'failing_plugin/__init__.py", line' in record["traceback"]
    assert set(load_table(sweep_dir / "episodes.parquet")["q_init"]) == {"zeros"}


# -- completeness, without a sweep ---------------------------------------------------------------

@pytest.fixture
def small_job(compose_config, tmp_path):
    cfg = compose_config("learner.episodes=20", "runs=2", "store=null", "figures=false")
    record = Job(cfg, tmp_path).run()
    return cfg, tmp_path, record


def test_a_finished_job_is_complete(small_job):
    cfg, job_dir, record = small_job
    assert completed(cfg, job_dir) == read_json(job_dir / "job.json")
    assert record["status"] == "ok" and record["key"] == job_key(cfg)


def test_a_failed_runs_record_is_not_complete(small_job):
    cfg, job_dir, _ = small_job
    write_json(job_dir / "job.json", {"status": "failed", "error": "RuntimeError: boom"})
    assert completed(cfg, job_dir) is None


def test_a_record_of_another_config_is_not_complete(small_job, compose_config):
    cfg, job_dir, _ = small_job
    assert completed(compose_config("learner.episodes=30", "runs=2", "store=null"), job_dir) is None
    # keys that do not change the numbers do not make a job incomplete
    assert completed(compose_config("learner.episodes=20", "runs=2", "store=null", "engine=reference", "chunk=7",
                                    "figures=true"), job_dir) is not None


@pytest.mark.parametrize("missing", ["episodes.parquet", "policies/run_1.npz"])
def test_a_record_whose_files_are_gone_is_not_complete(small_job, missing):
    cfg, job_dir, _ = small_job
    (job_dir / missing).unlink()
    assert completed(cfg, job_dir) is None


def test_resume_false_redoes_a_complete_job(small_job, compose_config):
    _, job_dir, _ = small_job
    assert completed(compose_config("learner.episodes=20", "runs=2", "store=null", "resume=false"), job_dir) is None


@pytest.mark.faults
def test_a_rerun_starts_from_a_clean_folder(compose_config, tmp_path):
    """Leftovers of a killed or different earlier run (more runs, temp files, a stale record) go."""
    big = compose_config("learner.episodes=20", "runs=3", "store=null", "figures=false")
    Job(big, tmp_path).run()
    (tmp_path / ".episodes.parquet.x1y2.tmp").write_bytes(b"half a file")
    (tmp_path / "policies" / ".run_0.npz.a1b2.tmp").write_bytes(b"half a file")
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text("kept: true\n")

    small = compose_config("learner.episodes=20", "runs=2", "store=null", "figures=false")
    assert completed(small, tmp_path) is None
    Job(small, tmp_path).run()
    files = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file())
    assert files == [".hydra/config.yaml", "episodes.parquet", "job.json", "policies/run_0.npz", "policies/run_0.yaml",
                     "policies/run_1.npz", "policies/run_1.yaml"]
    assert set(load_table(tmp_path / "episodes.parquet")["run"]) == {0, 1}
    assert completed(small, tmp_path) == read_json(tmp_path / "job.json")


@pytest.mark.faults
def test_job_records_mark_completeness_last(compose_config, tmp_path, monkeypatch):
    """A job killed while writing its table leaves no job.json, so it reads as incomplete."""
    import dribble.job_table

    cfg = compose_config("learner.episodes=20", "runs=2", "store=null", "figures=false")
    Job(cfg, tmp_path).run()

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # stands in for a kill: nothing after this point is written

    monkeypatch.setattr(dribble.job_table, "save_table", killed)
    with pytest.raises(KeyboardInterrupt):
        Job(cfg, tmp_path).run()
    assert not (tmp_path / "job.json").exists()
    assert completed(cfg, tmp_path) is None


@pytest.mark.faults
def test_a_full_disk_reports_the_jobs_first_error_not_the_failure_records(compose_config, tmp_path, monkeypatch):
    import errno

    import dribble.job_table
    import dribble.results
    from dribble.app import _locked_task

    def full(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(dribble.job_table, "save_table", full)  # the job's table cannot be written...
    monkeypatch.setattr(dribble.results, "write_json", full)  # ...nor its failure record
    cfg = compose_config("learner.episodes=5", "runs=1", "store=null", "figures=false")
    out = _locked_task(cfg, tmp_path, 0, True, [])
    assert out["status"] == "failed"
    assert out["error"] == f"OSError: [Errno 28] No space left on device: '{tmp_path / 'episodes.parquet'}'"


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.faults
@pytest.mark.slow
def test_workers_stop_when_their_launcher_is_killed_and_the_rerun_resumes(tmp_path):
    from dribble.watchdog import alive

    sweep_dir = tmp_path / "sweep"
    sweep_dir.parent.mkdir(exist_ok=True)
    args = SLOW_SWEEP + ["learner.episodes=300", "runs=2"] + LAUNCHERS["joblib"] + ["store=null"]
    proc = subprocess.Popen(sweep_command(sweep_dir, args), cwd=tmp_path, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:  # both jobs training
            if len([d for d in sweep_dir.glob("[0-9]*") if any(d.glob("policies/run_*.npz"))]) == 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before its launcher could be killed"
        workers = [p for p in children(proc.pid) if "loky" in Path(f"/proc/{p}/cmdline").read_text()]
        assert workers, "no worker process found"
        proc.kill()  # the launcher alone, as the OOM killer would
        proc.wait()
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(alive(p) for p in workers):
            time.sleep(0.1)
        assert not any(alive(p) for p in workers), "a worker outlived its launcher"
    finally:
        for p in [proc.pid, *workers]:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
    assert not (sweep_dir / "0" / "job.json").exists() and not (sweep_dir / "1" / "job.json").exists()
    # the same jobs again (the engine changes how a job runs, never its numbers or its folder): no lock held by
    # an orphan stops them
    rerun = [a for a in args if a != "engine=reference"] + ["engine=fast"]
    out = subprocess.run(sweep_command(sweep_dir, rerun), cwd=tmp_path, capture_output=True, text=True, timeout=600,
                         stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stdout + out.stderr
    assert pd.read_csv(sweep_dir / "jobs.csv")["status"].tolist() == ["ok", "ok"]


# A sweep of three jobs on two joblib workers, slow enough (the step-by-step engine) to kill a worker mid-job.
WORKER_SWEEP = ["q_init=zeros,optimistic,pessimistic", "learner.episodes=40", "runs=2", "store=null",
                *LAUNCHERS["joblib"]]


def describes_the_same_jobs(sweep_dir: Path, ok: list[int]) -> None:
    """Every file of the sweep folder tells of the same jobs: the collection's manifest, jobs.csv, the
    table, each job folder's record; a failed job's folder holds no result of its killed attempt."""
    import json

    from dribble.collect import MANIFEST
    from dribble.results import file_digest

    manifest = json.loads((sweep_dir / MANIFEST).read_text())
    jobs = pd.read_csv(sweep_dir / "jobs.csv")
    assert manifest["status"] == "complete" and manifest["ok"] == ok and manifest["jobs"] == jobs["job"].tolist()
    assert all(file_digest(sweep_dir / n) == d for n, d in manifest["files"].items())
    assert jobs.loc[jobs["status"] == "ok", "job"].tolist() == ok
    assert sorted(load_table(sweep_dir / "episodes.parquet")["job"].unique()) == ok
    for job, status in zip(jobs["job"], jobs["status"]):
        folder = sweep_dir / str(job)
        assert read_json(folder / "job.json")["status"] == status
        if status != "ok":
            assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()
                          and ".hydra" not in p.parts and p.name not in (".dribble.lock", "app.log")) == ["job.json"]


@pytest.mark.faults
@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher("joblib")])
def test_a_killed_worker_fails_its_job_alone_and_the_rerun_completes_it(tmp_path, name):
    """kill -9 of the worker running job 0 (as the OOM killer would): job 0 is recorded failed, jobs 1 and 2
    (killed with it by loky, or not started) run again, the sweep is collected and exits 1; the same command
    again redoes job 0 alone, and the tables equal an uninterrupted sweep's."""
    sweep_dir = tmp_path / "sweep"
    args = WORKER_SWEEP + ["engine=reference"]
    with open(tmp_path / "out.txt", "w") as log:
        proc = subprocess.Popen(sweep_command(sweep_dir, args), cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        try:
            job = sweep_dir / "0"
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and proc.poll() is None:  # job 0 in the middle of its runs
                if (job / "policies" / "run_0.npz").exists() and not (job / "job.json").exists():
                    break
                time.sleep(0.02)
            assert proc.poll() is None and not (job / "job.json").exists(), "job 0 ended before it could be killed"
            worker = int((job / ".dribble.lock").read_text())  # the job folder's lock names the worker holding it
            assert worker != proc.pid
            os.kill(worker, signal.SIGKILL)
            proc.wait(timeout=120)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    out = (tmp_path / "out.txt").read_text()
    assert proc.returncode == 1, out
    error = "worker killed by signal 9 (SIGKILL: out of memory, or killed from outside)"
    assert f"dribble: failed jobs:\n  0: failed: {error}" in out
    jobs = pd.read_csv(sweep_dir / "jobs.csv")
    assert jobs["status"].tolist() == ["failed", "ok", "ok"] and jobs.loc[0, "error"] == error
    describes_the_same_jobs(sweep_dir, ok=[1, 2])

    uninterrupted = tmp_path / "uninterrupted" / "sweep"
    uninterrupted.parent.mkdir()
    # the same jobs under the basic launcher (the launcher and the engine change how a job runs, never its numbers)
    run_sweep(uninterrupted, WORKER_SWEEP[:4])
    for job in ("1", "2"):
        pd.testing.assert_frame_equal(load_table(sweep_dir / job / "episodes.parquet"),
                                      load_table(uninterrupted / job / "episodes.parquet"))

    rerun = subprocess.run(sweep_command(sweep_dir, WORKER_SWEEP), cwd=tmp_path, capture_output=True, text=True,
                           timeout=120, stdin=subprocess.DEVNULL)  # at once: no lock of a dead worker stops it
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    for job in (1, 2):
        assert f"job {job}: skipped (complete)" in rerun.stdout + rerun.stderr
    pd.testing.assert_frame_equal(load_table(sweep_dir / "episodes.parquet"),
                                  load_table(uninterrupted / "episodes.parquet"))
    describes_the_same_jobs(sweep_dir, ok=[0, 1, 2])


@pytest.mark.faults
def test_worker_deaths_are_seen_in_the_order_they_happen():
    """The launching process knows which worker died first, though loky kills the others a moment later."""
    from dribble.joblib_launch import Deaths

    if not hasattr(os, "pidfd_open"):
        pytest.skip("no pidfds on this system")
    first, second = (subprocess.Popen(["sleep", "30"]) for _ in range(2))
    try:
        with Deaths(interval=0.01) as deaths:
            time.sleep(0.2)  # both seen
            first.kill()
            first.wait()
            second.kill()  # at once, as loky kills the other workers
            second.wait()
            deadline = time.monotonic() + 5
            while len(deaths.order) < 2 and time.monotonic() < deadline:
                time.sleep(0.01)
        assert deaths.order == [first.pid, second.pid]
    finally:
        for p in (first, second):
            p.kill()
            p.wait()


def test_a_workers_death_is_one_line_from_lokys_exit_codes():
    pytest.importorskip("joblib")
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    from dribble.joblib_launch import death_message

    def loky(codes: str) -> TerminatedWorkerError:
        return TerminatedWorkerError(f"A worker process managed by the executor was unexpectedly terminated.\n"
                                     f"The exit codes of the workers are {codes}\nDetailed tracebacks ...")

    assert death_message(loky("{SIGKILL(-9)}")) == ("worker killed by signal 9 (SIGKILL: out of memory, or killed "
                                                     "from outside)")
    assert death_message(loky("{SIGSEGV(-11)}")).startswith("worker killed by signal 11 (SIGSEGV")
    assert death_message(loky("{EXIT(3)}")) == "worker exited with status 3 in the middle of the job"
    assert death_message(loky("{}")) == "its worker died (loky's TerminatedWorkerError)"
