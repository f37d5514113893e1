"""One sweep under Hydra's launchers: basic, joblib, submitit_local, submitit_slurm, ray.

Every launcher must give the same collected table, run its workers single-threaded, find the
plugins inside its worker processes, and report the sweep's progress (docs/scaling.md). Slurm
runs through stand-ins for sbatch, srun and sacct that run the job array on this machine; ray
only where hydra-ray-launcher is installed.
"""
from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from omegaconf import OmegaConf

from dribble.app import BASIC_SWEEPER, THREAD_VARS, sweep_size
from dribble.results import load_table

SWEEP = ["q_init=zeros,optimistic", "learner.episodes=40", "runs=2"]
PROGRESS = "++hydra.callbacks.progress._target_=dribble.app.SweepProgress"  # also set in dribble/conf/config.yaml
LAUNCHERS = {
    "basic": [],
    "joblib": ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
    "submitit_local": ["hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10"],
    # the keys docs/scaling.md tells a Slurm user to set
    "submitit_slurm": ["hydra/launcher=submitit_slurm", "hydra.launcher.partition=cpu", "hydra.launcher.timeout_min=30",
                       "hydra.launcher.cpus_per_task=1"],
    "ray": ["hydra/launcher=ray", "+hydra.launcher.ray.init.num_cpus=2"],
}
PLUGIN = {"joblib": ("hydra_joblib_launcher", "launchers"), "submitit_local": ("hydra_submitit_launcher", "launchers"),
          "submitit_slurm": ("hydra_submitit_launcher", "launchers"), "ray": ("hydra_ray_launcher", "ray")}


def launcher(name: str):
    """A test parameter for a launcher, skipped where its Hydra plugin is not installed."""
    if name not in PLUGIN:
        return name
    module, extra = PLUGIN[name]
    missing = importlib.util.find_spec(f"hydra_plugins.{module}") is None
    return pytest.param(name, marks=pytest.mark.skipif(missing, reason=f"{module} is not installed "
                                                                         f"(pip install -e '.[{extra}]')"))

FAKE_SLURM = r'''
"""Stand-ins for sbatch, srun, sacct and scancel: a job array runs as processes on this machine."""
import os, re, subprocess, sys
from pathlib import Path

STATE = Path(os.environ["FAKE_SLURM_DIR"])


def set_state(name, state):  # atomically: sacct may read it at any moment
    tmp = STATE / f".{name}.tmp"
    tmp.write_text(state)
    os.replace(tmp, STATE / f"{name}.state")


def sbatch(script):  # every task of the array starts at once, with Slurm's variables
    text = Path(script).read_text()
    array = re.search(r"^#SBATCH --array=(\d+)-(\d+)", text, re.M)
    job = str(1000 + len(list(STATE.glob("*.sbatch"))))
    (STATE / f"{job}.sbatch").write_text(text)
    for task in range(int(array[1]), int(array[2]) + 1):
        set_state(f"{job}_{task}", "PENDING")
        env = {**os.environ, "SLURM_JOB_ID": f"{job}{task:03d}", "SLURM_ARRAY_JOB_ID": job,
               "SLURM_ARRAY_TASK_ID": str(task), "SLURM_JOB_NODELIST": "localhost"}
        subprocess.Popen([sys.executable, __file__, "task", script, f"{job}_{task}"], env=env, start_new_session=True,
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    print(f"Submitted batch job {job}")


def task(script, name):
    set_state(name, "RUNNING")
    ok = subprocess.call(["bash", script]) == 0
    set_state(name, "COMPLETED" if ok else "FAILED")


def srun(args):  # srun --unbuffered --output PATTERN [--error PATTERN] COMMAND...
    files = {}
    while args[0].startswith("--"):
        flag = args.pop(0)
        if flag in ("--output", "--error"):
            files[flag] = args.pop(0)
    ids = {"%A": os.environ["SLURM_ARRAY_JOB_ID"], "%a": os.environ["SLURM_ARRAY_TASK_ID"],
           "%j": os.environ["SLURM_JOB_ID"], "%t": "0"}
    out, err = (open(re.sub(r"%[Aajt]", lambda m: ids[m[0]], files[f]), "a") for f in ("--output", "--error"))
    sys.exit(subprocess.call(args, stdout=out, stderr=err))


def sacct(args):  # sacct -o JobID,State,NodeList --parsable2 -j JOB ...
    print("JobID|State|NodeList")
    for job in [args[i + 1] for i, a in enumerate(args) if a == "-j"]:
        for state in sorted(STATE.glob(f"{job}_*.state")):
            print(f"{state.stem}|{state.read_text()}|localhost")


command, args = sys.argv[1], sys.argv[2:]
{"sbatch": lambda: sbatch(args[-1]), "task": lambda: task(*args), "srun": lambda: srun(args),
 "sacct": lambda: sacct(args), "scancel": lambda: None}[command]()
'''


def fake_slurm(root: Path) -> dict:
    """Put sbatch, srun, sacct and scancel stand-ins first on PATH; returns the variables to add."""
    (root / "bin").mkdir(parents=True)
    (root / "state").mkdir()
    (root / "fake_slurm.py").write_text(FAKE_SLURM)
    for command in ("sbatch", "srun", "sacct", "scancel"):
        shim = root / "bin" / command
        shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{root / "fake_slurm.py"}" {command} "$@"\n')
        shim.chmod(0o755)
    return {"PATH": f"{root / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}", "FAKE_SLURM_DIR": str(root / "state")}


def run_sweep(sweep_dir: Path, args: list[str], env: dict | None = None, timeout: float = 600,
              ok: bool = True) -> subprocess.CompletedProcess:
    """``python -m dribble -m ARGS`` into ``sweep_dir``, output as a pipe (not a terminal)."""
    command = [sys.executable, "-m", "dribble", "-m", *args, f"hydra.sweep.dir={sweep_dir}", "store=null",
               "figures=false"]
    out = subprocess.run(command, cwd=sweep_dir.parent, env=env, stdin=subprocess.DEVNULL, capture_output=True,
                         text=True, timeout=timeout)
    if ok:
        assert out.returncode == 0, f"{' '.join(command)} failed:\n{out.stdout}\n{out.stderr}"
    return out


def unthreaded_env() -> dict:
    """This environment without the thread variables: dribble itself must set them."""
    return {k: v for k, v in os.environ.items() if k not in THREAD_VARS}


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """``sweeps(name)``: the same sweep under launcher ``name``, run once: (sweep dir, output)."""
    done = {}

    def _sweep(name: str):
        if name not in done:
            sweep_dir = tmp_path_factory.mktemp(name) / "sweep"
            env = unthreaded_env()
            if name == "submitit_slurm":
                env.update(fake_slurm(sweep_dir.parent / "slurm"))
            args = SWEEP + LAUNCHERS[name] + [PROGRESS, "hydra.verbose=dribble"]
            done[name] = sweep_dir, run_sweep(sweep_dir, args, env=env)
        return done[name]

    return _sweep


def collected(sweep_dir: Path) -> pd.DataFrame:
    return load_table(sweep_dir / "episodes.parquet")


@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher(n) for n in ("joblib", "submitit_local", "submitit_slurm", "ray")])
def test_launchers_give_the_basic_launchers_table(sweeps, name):
    basic, _ = sweeps("basic")
    other, _ = sweeps(name)
    expected = collected(basic)
    assert sorted(expected["job"].unique()) == [0, 1] and set(expected["q_init"]) == {"zeros", "optimistic"}
    pd.testing.assert_frame_equal(collected(other), expected)  # the job numbers agree too
    assert pd.read_csv(other / "jobs.csv")["status"].tolist() == ["ok", "ok"]


@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher(n) for n in ("basic", "joblib", "submitit_local", "submitit_slurm", "ray")])
def test_every_worker_runs_single_threaded(sweeps, name):
    """Numba read NUMBA_NUM_THREADS=1 at import in the worker ("of 1"), though the caller did not set it."""
    sweep_dir, _ = sweeps(name)
    for job in ("0", "1"):
        lines = re.findall(r"worker \d+ threads: numba (\d+) of (\d+), (.*)", (sweep_dir / job / "app.log").read_text())
        assert lines, f"job {job} logged no thread line"
        numba_threads, numba_at_import, env = lines[0]
        assert (numba_threads, numba_at_import) == ("1", "1")
        assert env.split() == [f"{v}=1" for v in THREAD_VARS]


NUMBA_FIRST = """
import numba  # before the job, without NUMBA_NUM_THREADS: its pool sized from the CPUs
from dribble.app import _single_threaded
_single_threaded()
print(numba.njit(lambda x: x + 1)(1), numba.get_num_threads())  # a compilation after it
"""


def test_a_worker_that_imported_numba_without_the_variable_compiles_on_one_thread():
    """A Ray worker's environment is its node's, not the launching process's: numba is imported there
    before the job, without NUMBA_NUM_THREADS. The job runs numba on one thread, and its compilations do
    not fail ("Cannot set NUMBA_NUM_THREADS to a different value once the threads have been launched":
    numba re-reads the variable at each compilation)."""
    out = subprocess.run([sys.executable, "-c", NUMBA_FIRST], env=unthreaded_env(), capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2", "1"]


@pytest.mark.slow
def test_basic_launcher_reports_jobs_done_failed_and_remaining(sweeps):
    _, out = sweeps("basic")
    log = out.stdout + out.stderr
    assert re.search(r"job 0: ok in [\d.]+s \| sweep: 1 done, 0 failed, 1 remaining", log), log
    assert re.search(r"job 1: ok in [\d.]+s \| sweep: 2 done, 0 failed, 0 remaining", log), log
    # not a terminal: a few log lines per run, never one per chunk of episodes
    assert len(re.findall(r"run \d/2: \d+/40 episodes", log)) <= 2 * 2 * 5


@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher("joblib")])
def test_joblib_workers_report_their_own_jobs_and_the_sweep_is_summarized(sweeps, name):
    _, out = sweeps(name)
    log = out.stdout + out.stderr
    for job in (0, 1):
        assert re.search(rf"job {job}: ok in [\d.]+s$", log, re.MULTILINE), log  # no counts a worker cannot know
    assert "2 jobs ok, 0 failed or unfinished" in log


@pytest.mark.slow
@pytest.mark.parametrize("name", [launcher("submitit_slurm")])
def test_slurm_jobs_are_submitted_as_one_array_with_the_users_keys(sweeps, name):
    sweep_dir, _ = sweeps(name)
    (script,) = (sweep_dir.parent / "slurm" / "state").glob("*.sbatch")
    directives = set(re.findall(r"^#SBATCH (\S+)", script.read_text(), re.MULTILINE))
    assert {"--array=0-1%2", "--partition=cpu", "--time=30", "--cpus-per-task=1"} <= directives


def test_sweep_size_counts_the_basic_sweepers_jobs():
    config = OmegaConf.create({"hydra": {"sweeper": {"_target_": BASIC_SWEEPER, "params": {"method": "a,b,c"}},
                                         "overrides": {"task": ["q_init=zeros,optimistic", "runs=2"]}}})
    assert sweep_size(config) == 6
    config.hydra.overrides.task = ["method=a", "seed=range(4)"]  # the command line overrides the experiment
    assert sweep_size(config) == 4
    config.hydra.sweeper._target_ = "hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper"
    assert sweep_size(config) is None
