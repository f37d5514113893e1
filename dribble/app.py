"""The ``dribble`` command: a Hydra app whose job trains and tests one configuration.

    dribble                                   # DL, zeros, original profile (dribble/conf/config.yaml)
    dribble q_init=optimistic learner.episodes=2000 simulator.noise=0.05
    dribble experiment=exp1_dl                # a whole experiment of the paper (a multirun)
    dribble -m q_init=zeros,optimistic hydra/launcher=joblib   # jobs side by side (docs/scaling.md)
    dribble --help                            # every config group and value

A sweep is resumable: the same command with the same ``hydra.sweep.dir`` skips the jobs whose
results are complete and redoes the others (``dribble.job_folder.completed``).
"""
from __future__ import annotations

import logging
import math
import os
import sys
import traceback
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobReturn, JobStatus
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf, open_dict

from . import registry
from .config import ConfigError, error_line, summarize
from .schema import CONF_DIR

log = logging.getLogger("dribble")
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
BASIC_SWEEPER = "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"


def _single_threaded() -> None:
    """Jobs of a sweep run side by side, one per core: keep BLAS and numba to one thread each.

    BLAS and numba read these variables once, when numpy and numba are first imported, so ``main``
    sets them before importing either; launcher workers (joblib, submitit, Slurm with its default
    ``--export=ALL``) start from the launching process's environment and inherit them. A worker
    may import numba before its job starts (unpickling the job imports the plugins), so the job
    also sets numba's thread count at run time. A value the user exported wins.

    A worker that imported numba without the variable (a Ray worker: its environment is its node's
    ``ray start``, not the launching process's) sized numba's pool from its CPUs; the variable is then
    left unset, as numba re-reads it at each compilation and refuses a new value once the pool has
    started ("Cannot set NUMBA_NUM_THREADS ... once the threads have been launched"): the job uses one
    thread of that pool.
    """
    numba = sys.modules.get("numba")
    for var in THREAD_VARS:
        if not (var == "NUMBA_NUM_THREADS" and numba is not None):
            os.environ.setdefault(var, "1")
    if numba is not None:
        wanted = int(os.environ.get("NUMBA_NUM_THREADS", "1"))
        numba.set_num_threads(min(wanted, numba.config.NUMBA_NUM_THREADS))


def _log_threads() -> None:
    """One debug line per job (``hydra.verbose=dribble`` shows it): the threads this worker uses."""
    import numba

    log.debug("worker %d threads: numba %d of %d, %s", os.getpid(), numba.get_num_threads(),
              numba.config.NUMBA_NUM_THREADS, " ".join(f"{v}={os.environ.get(v)}" for v in THREAD_VARS))


def _full_error() -> bool:
    """Whether the user asked for full tracebacks (``main`` sets HYDRA_FULL_ERROR for Hydra itself)."""
    return os.environ.get("DRIBBLE_FULL_ERROR", os.environ.get("HYDRA_FULL_ERROR", "")) == "1"


def task(cfg: DictConfig) -> dict:
    """One job. In a sweep a failing job is recorded (job.json) and the others go on.

    The job folder is locked while the job reads and writes it: a second process on the same folder
    (a second command, a requeued Slurm job) fails at once and writes nothing there.
    """
    from .locks import locked

    from .watchdog import watch_launcher

    _single_threaded()
    watch_launcher()  # a launcher's worker stops when its launcher dies
    registry.load_plugins()  # discovery is per process: also inside launcher worker processes
    _log_threads()
    hc = HydraConfig.get()
    job_dir = Path(hc.runtime.output_dir)
    multirun = hc.mode == RunMode.MULTIRUN
    overrides = OmegaConf.to_container(hc.overrides.task)  # as typed: an interpolation in one may not resolve
    from .runner import Progress

    Progress.live = not multirun or hc.launcher._target_.endswith("BasicLauncher")
    job_num = hc.job.num if multirun else None
    try:
        with locked(job_dir, "job folder"):
            return _locked_task(cfg, job_dir, job_num, multirun, overrides)
    finally:
        _release_memory()


def _release_memory() -> None:
    """Give what a finished job freed back to the system: a launcher's worker runs job after job, and
    its allocators (malloc's, arrow's) otherwise keep every job's largest heap as the next one's start."""
    import ctypes
    import gc

    gc.collect()
    if "pyarrow" in sys.modules:
        sys.modules["pyarrow"].default_memory_pool().release_unused()
    try:
        ctypes.CDLL(None).malloc_trim(0)  # glibc; other C libraries have no such call
    except (AttributeError, OSError):
        pass


def _locked_task(cfg: DictConfig, job_dir: Path, job_num, multirun: bool, overrides) -> dict:
    from .job import Job
    from .job_folder import check_complete
    from .objective import returned as _returned
    from .results import write_json

    try:
        record, why = check_complete(cfg, job_dir)
        if record is not None:
            log.info("job %s is complete: skipped (resume=false to redo it); results in %s", record["method"], job_dir)
            return _returned(cfg, {**record, "resumed": True})
        if why:
            log.info("job in %s is redone: %s", job_dir, why)
        record = Job(cfg, job_dir, job_num).run()
        log.info("job %s: results in %s", record["method"], job_dir)  # every job's last line names its folder
        return _returned(cfg, record)
    except Exception as e:  # recorded, so the sweep goes on and collection sees it
        message = str(e) if isinstance(e, ConfigError) else f"{type(e).__name__}: {summarize(e)}"
        try:
            write_json(job_dir / "job.json", {"status": "failed", "error": message,
                                              "traceback": traceback.format_exc(), "overrides": overrides})
        except OSError as unwritten:  # a full disk: the job's own error is the one to report, not this one
            log.error("the failure record could not be written (%s: %s)", unwritten.strerror or unwritten,
                      unwritten.filename)
        log.error("job failed: %s", message)
        if _full_error():
            raise
        if not multirun:
            print(f"dribble: error: {message}", file=sys.stderr)
            sys.exit(1)
        return _returned(cfg, {"status": "failed", "error": message, "objective": math.inf})


def sweep_jobs(config: DictConfig) -> list[list[str]] | None:
    """Each job's overrides, as the basic sweeper makes them (None for other sweepers)."""
    if config.hydra.sweeper.get("_target_") != BASIC_SWEEPER:
        return None
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = [f"{k}={v}" for k, v in (config.hydra.sweeper.get("params") or {}).items()]
    try:
        overrides = OverridesParser.create().parse_overrides(params + list(config.hydra.overrides.task))
        return [list(job) for batch in BasicSweeper.split_arguments(overrides, None) for job in batch]
    except Exception:  # e.g. a glob() sweep, which needs the config loader: unknown
        return None


def sweep_size(config: DictConfig) -> int | None:
    """How many jobs the basic sweeper makes of this sweep (None for other sweepers)."""
    jobs = sweep_jobs(config)
    return None if jobs is None else len(jobs)


def check_sweep(config: DictConfig) -> None:
    """Every job's own values and plugin configs checked before the first job trains: a domain error in
    job 9 is found now, not after jobs 0-8 have run. One line naming the job and its overrides, exit 1."""
    from hydra.core.global_hydra import GlobalHydra

    from .job_checks import check_top_level
    from .runner import plugin_config

    shards, sweeper = config.get("shards"), config.hydra.sweeper.get("_target_")
    if isinstance(shards, int) and shards > 1 and sweeper != BASIC_SWEEPER:  # its shard=range(...) is no sweep there
        print(f"dribble: error: shards={shards}: expected 1 with the sweeper {sweeper} (shards are jobs of the basic "
              "sweeper); no job of the sweep was run", file=sys.stderr)
        raise SystemExit(1)
    jobs = sweep_jobs(config)
    if not jobs or len(jobs) < 2 or not GlobalHydra.instance().is_initialized():
        return
    loader = GlobalHydra.instance().hydra.config_loader
    for num, overrides in enumerate(jobs):
        try:
            cfg = loader.load_sweep_config(config, overrides)
            with open_dict(cfg):
                del cfg["hydra"]
            check_top_level(cfg)
            for kind in registry.KINDS:
                plugin_config(kind, cfg[kind])
        except ConfigError as e:
            swept = [o for o in overrides if not all(o in other for other in jobs)]  # what tells this job apart
            print(f"dribble: error: job {num} ({' '.join(swept or overrides)}): {e}; no job of the sweep was run",
                  file=sys.stderr)
            raise SystemExit(1) from None
        except Exception:  # composing it fails the same way when the job runs, with Hydra's own message
            return


def job_status(job_return: JobReturn) -> str:
    """``ok``, ``skipped (complete)`` or ``failed: <error>`` for a finished job."""
    if job_return.status != JobStatus.COMPLETED:
        return f"failed: {job_return._return_value!r}"
    if isinstance(job_return.return_value, float):  # a score for the sweeper (objective.name)
        return f"ok, objective {job_return.return_value:.4g}"
    value = job_return.return_value if isinstance(job_return.return_value, dict) else {}
    if value.get("status") != "ok":
        return f"failed: {value.get('error', '?')}"
    return "skipped (complete)" if value.get("resumed") else f"ok in {value.get('seconds', 0.0):.1f}s"


class SweepProgress(Callback):
    """How far a sweep is: one log line per finished job, with the jobs done, failed and remaining.

    Hydra calls ``on_job_end`` in the process that ran the job. With the basic launcher that is
    the launching process, which sees every job and counts them; a joblib, submitit or ray worker
    sees only its own job, so it logs that job's line, and the collect callback's summary closes
    the sweep. One line per job, whether or not the output is a terminal.
    """

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        from . import joblib_launch, ray_launch
        from .watchdog import mark_launcher

        check_sweep(config)
        mark_launcher()  # before the launcher starts any worker
        joblib_launch.install()  # a joblib sweep survives the death of a worker
        ray_launch.install()  # a Ray sweep connects to a running cluster
        self.launcher_pid, self.total = os.getpid(), sweep_size(config)
        self.done = self.failed = 0

    def on_job_end(self, config: DictConfig, job_return: JobReturn, **kwargs: Any) -> None:
        if config.hydra.mode != RunMode.MULTIRUN:  # a single run has no sweep to report on
            return
        status = job_status(job_return)
        job = f"job {config.hydra.job.num}"
        if os.getpid() != getattr(self, "launcher_pid", None):  # a worker: other jobs are not seen here
            log.info("%s: %s", job, status)
            return
        self.done += 1
        self.failed += status.startswith("failed")
        remaining = "" if self.total is None else f", {self.total - self.done} remaining"
        log.info("%s: %s | sweep: %d done, %d failed%s", job, status, self.done, self.failed, remaining)


class RunFolderLock(Callback):
    """A single run's folder locked from before Hydra writes into it (its log, ``.hydra/``) to the run's
    end: a second command into the same ``hydra.run.dir`` stops in one line and changes nothing there.
    (A sweep's job folders are inside the sweep's own lock, and each job locks its folder in the task.)"""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        from .locks import LockedError, hold

        try:
            hold(Path(config.hydra.run.dir), "job folder")
        except LockedError as e:
            print(f"dribble: error: {e}", file=sys.stderr)
            raise SystemExit(1) from None  # not an Exception: Hydra would make it a warning and go on

    def on_run_end(self, config: DictConfig, **kwargs: Any) -> None:
        from .locks import let_go

        let_go(Path(config.hydra.run.dir))


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt so the sweep unwinds and stops its workers."""


def _terminate(signum, frame) -> None:
    raise Terminated(signum)


def _stop_workers(grace: float = 5.0) -> None:
    """Stop every worker process this one started (joblib's loky workers, submitit_local's jobs), so
    none goes on writing into the sweep folder after the command has ended: SIGTERM, then SIGKILL."""
    import signal
    import time

    from .watchdog import children

    pids = children()
    for pid in pids:
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass
    deadline = time.monotonic() + grace
    while pids and time.monotonic() < deadline:
        pids = [p for p in pids if _alive(p)]
        time.sleep(0.05)
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def _alive(pid: int) -> bool:
    try:
        done, _ = os.waitpid(pid, os.WNOHANG)
        return done == 0
    except ChildProcessError:  # not ours to reap: ask the kernel
        try:
            os.kill(pid, 0)
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            return state != "Z"
        except OSError:
            return False


def version_line() -> str:
    """``dribble --version``: dribble's version, and Hydra's and Python's, which it runs on."""
    from . import __version__

    return f"dribble {__version__} (Hydra {hydra.__version__}, Python {sys.version.split()[0]})"


def _interruptible() -> None:
    """Ctrl-C and SIGTERM stop dribble (a sweep's workers with it, one line said) even when the process
    that started it ignored or blocked them: a signal disposition and mask are inherited, and a sweep
    that cannot be stopped would run on, and end 0, after its user asked it to stop."""
    import signal

    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _terminate)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def _register_sweeper() -> None:
    """hydra/sweeper=optuna_study's class registered with Hydra by hand: Hydra finds plugins by listing
    the hydra_plugins namespace's modules, which misses a package installed in editable mode."""
    from hydra.core.plugins import Plugins
    from hydra_plugins.dribble_optuna_sweeper.optuna_study_sweeper import OptunaStudySweeper

    Plugins.instance().register(OptunaStudySweeper)


def main() -> None:
    if "--version" in sys.argv[1:]:  # Hydra's own --version would print only Hydra's
        print(version_line())
        return
    from . import config_code

    trusted = config_code.TRUST_FLAG in sys.argv[1:]
    if trusted:  # ours, not Hydra's: taken off before Hydra reads the command line
        sys.argv = [a for a in sys.argv if a != config_code.TRUST_FLAG]
    config_code.install(trusted)
    from .replicates import shard_argv

    try:
        sys.argv = shard_argv(sys.argv)  # shards=N: the basic sweeper's shard=range(0,N)
    except ConfigError as e:
        print(f"dribble: error: {e}", file=sys.stderr)
        sys.exit(1)
    _single_threaded()  # before numpy and numba are imported, so that every worker inherits it
    registry.load_plugins()  # registers every plugin's config in Hydra's ConfigStore
    from .schema import store_schema

    store_schema()
    _register_sweeper()
    # Hydra prints its own errors (an unknown key, a wrong type, a bad override) over several lines
    # and without the value; with HYDRA_FULL_ERROR=1 it raises them instead, and we print one line.
    os.environ.setdefault("DRIBBLE_FULL_ERROR", os.environ.get("HYDRA_FULL_ERROR", ""))
    os.environ["HYDRA_FULL_ERROR"] = "1"
    from .locks import LockedError

    _interruptible()
    try:
        hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")(task)()
    except (KeyboardInterrupt, Terminated) as e:
        _stop_workers()
        if _full_error():
            raise
        print("dribble: interrupted; rerun the same command to resume", file=sys.stderr)
        sys.exit(130 if isinstance(e, KeyboardInterrupt) else 143)
    except Exception as e:
        _stop_workers()
        if _full_error():
            raise
        locked = e if isinstance(e, LockedError) else e.__cause__ if isinstance(e.__cause__, LockedError) else None
        message = str(locked) if locked else error_line(e, sys.argv[1:])
        if "requires --multirun" in message and "shard=range(0," in message:  # shard_argv's sweep, not typed
            message = "shards: one job per shard needs a sweep: add -m (or give shard=K to run shard K alone)"
        print(f"dribble: error: {message}", file=sys.stderr)
        sys.exit(1)
    # Failures are read from the collected job records, not from this process's memory: with
    # joblib, submitit or ray the jobs ran in other processes.
    from .collect import LAST_SWEEP

    from .collect import check_collected

    check_collected(LAST_SWEEP)
    if LAST_SWEEP.get("error"):  # Hydra turns a callback's exception into a warning: fail here instead
        print(f"dribble: error: {LAST_SWEEP['error']}", file=sys.stderr)
        sys.exit(1)
    failed = LAST_SWEEP.get("failed", [])
    if failed:
        print("dribble: failed jobs:\n  " + "\n  ".join(failed), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
