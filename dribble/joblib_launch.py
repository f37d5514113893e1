"""A joblib sweep survives the death of one of its workers.

Hydra's joblib launcher runs a sweep's jobs in loky worker processes. When a worker dies from
outside (the OOM killer, ``kill -9``, a crash of the interpreter), loky kills every other worker
and the whole launch raises ``TerminatedWorkerError``: no job's return reaches the sweeper, and the
sweep is never collected. :func:`install` makes the joblib launcher's ``launch`` this module's
:func:`launch`, in the launching process only: the same jobs, run by Hydra's own ``execute_job`` in
the same loky workers, but

- the launching process watches its worker processes die (:class:`Deaths`: a pidfd per child,
  which the kernel makes readable at the child's death, so the worker that died first is known
  even though loky kills the others a moment later);
- on ``TerminatedWorkerError``, the job that worker was running (its job folder's lock names the
  worker, ``dribble.locks``) gets a failure record, ``job.json`` saying ``worker killed by signal
  9 (...)``, and a failed return; the other unfinished jobs (killed with it, or not started yet)
  run again once the killed workers are gone (a job's numbers depend on its config alone, so a
  job run again gives the table it would have given);
- every job's return reaches the sweeper, the sweep is collected, and the command exits 1 naming
  the failed job. The same command run again redoes that job and skips the others.
"""
from __future__ import annotations

import logging
import math
import os
import re
import select
import signal
import threading
import time
from pathlib import Path
from typing import Any, Sequence

log = logging.getLogger("dribble")
HYDRA_JOBLIB = "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"


def install() -> None:
    """In the launching process, once Hydra has found its plugins (``SweepProgress.on_multirun_start``):
    Hydra's joblib launcher, where it is installed, launches through :func:`launch`. (Hydra executes each
    plugin module again as it scans them, so the class patched is the one it found.)"""
    from hydra.core.plugins import Plugins

    joblib_launcher = Plugins.instance().class_name_to_class.get(HYDRA_JOBLIB)
    if joblib_launcher is not None:
        joblib_launcher.launch = launch


def _run(idx: int, overrides: Sequence[str], hydra_context, config, task_function, singleton_state):
    """In a worker: job ``idx`` as Hydra's joblib launcher runs it, returned with its number."""
    from hydra_plugins.hydra_joblib_launcher._core import execute_job

    return idx, execute_job(idx, overrides, hydra_context, config, task_function, singleton_state)


class Deaths:
    """The order in which this process's children die, as the kernel reports it: a thread holds a
    pidfd for each child (new children are looked for every ``interval`` seconds) and polls them;
    a pidfd becomes readable when its process ends. Empty where pidfds are not available (Linux < 5.3)."""

    def __init__(self, interval: float = 0.05) -> None:
        self.order: list[int] = []
        self.interval = interval
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="dribble-worker-deaths", daemon=True)

    def __enter__(self) -> "Deaths":
        if hasattr(os, "pidfd_open"):
            self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def _watch(self) -> None:
        from .watchdog import children

        poller, fds = select.poll(), {}  # fd -> pid
        seen: set[int] = set()
        try:
            while not self._stop.is_set():
                for pid in children():
                    if pid in seen:
                        continue
                    seen.add(pid)
                    try:
                        fd = os.pidfd_open(pid)
                    except OSError:  # gone already, or no pidfds here
                        continue
                    fds[fd] = pid
                    poller.register(fd, select.POLLIN)
                for fd, _ in poller.poll(self.interval * 1000):
                    self.order.append(fds.pop(fd))
                    poller.unregister(fd)
                    os.close(fd)
        finally:
            for fd in fds:
                os.close(fd)


def death_message(error: BaseException) -> str:
    """One line for how the worker ended, from loky's error (its exit codes, e.g. ``{SIGKILL(-9)}``)."""
    codes = {int(c) for c in re.findall(r"\((-?\d+)\)", str(error).split("exit codes of the workers are", 1)[-1])}
    if len(codes) != 1:
        return "its worker died (loky's TerminatedWorkerError)"
    code = codes.pop()
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = "signal"
        return f"worker killed by signal {-code} ({name}: out of memory, or killed from outside)"
    return f"worker exited with status {code} in the middle of the job"


def _job(launcher, idx: int, overrides: Sequence[str]):
    """Job ``idx``'s config, task config and folder, made in this process as the worker makes them."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf, open_dict

    sweep_config = launcher.hydra_context.config_loader.load_sweep_config(launcher.config, list(overrides))
    with open_dict(sweep_config):
        sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
        sweep_config.hydra.job.num = idx
    held = HydraConfig.instance().cfg
    HydraConfig.instance().set_config(sweep_config)  # as run_job does: the folder may name hydra's values
    try:
        job_dir = Path(str(OmegaConf.select(sweep_config, "hydra.sweep.dir")),
                       str(OmegaConf.select(sweep_config, "hydra.sweep.subdir")))
    finally:
        HydraConfig.instance().cfg = held
    task_cfg = sweep_config.copy()
    with open_dict(task_cfg):
        del task_cfg["hydra"]
    return sweep_config, task_cfg, job_dir.absolute()


def _job_dir(launcher, idx: int, overrides: Sequence[str]) -> Path:
    """Job ``idx``'s folder: ``hydra.sweep.dir/idx`` with Hydra's default subdir, else as the worker makes it."""
    from omegaconf import OmegaConf

    sweep = launcher.config.hydra.sweep
    if OmegaConf.to_container(sweep, resolve=False).get("subdir") == "${hydra.job.num}":
        return Path(str(sweep.dir), str(idx)).absolute()
    return _job(launcher, idx, overrides)[2]


def _worker(job_dir: Path, since: float) -> tuple[int, int] | None:
    """(PID, when) of the worker that started the job in ``job_dir`` since ``since`` (its lock file
    names it), or None if no worker started it."""
    from .locks import LOCK_NAME

    lock = job_dir / LOCK_NAME
    try:
        when = lock.stat().st_mtime_ns
        pid = lock.read_text().strip()
    except OSError:
        return None
    return (int(pid), when) if pid.isdigit() and when >= since * 1e9 else None


def _failed(launcher, idx: int, overrides: Sequence[str], message: str):
    """The job's failure record written in its folder, and its return for the sweeper."""
    from hydra.core.utils import JobReturn, JobStatus

    from .job_folder import clear_results
    from .locks import LockedError, locked
    from .objective import returned
    from .results import write_json

    sweep_config, task_cfg, job_dir = _job(launcher, idx, overrides)
    log.error("job %d: failed: %s", idx, message)
    try:
        with locked(job_dir, "job folder"):
            clear_results(job_dir)  # what the killed attempt had written: the folder holds no half a job
            write_json(job_dir / "job.json", {"status": "failed", "error": message, "overrides": list(overrides)})
    except (LockedError, OSError) as e:
        log.error("job %d: its failure record could not be written (%s)", idx, e)
    return JobReturn(overrides=list(overrides), cfg=task_cfg, hydra_cfg=sweep_config, working_dir=str(job_dir),
                     task_name=sweep_config.hydra.job.name, status=JobStatus.COMPLETED,
                     _return_value=returned(task_cfg, {"status": "failed", "error": message, "objective": math.inf}))


def _wait_gone(pids: set[int], timeout: float = 30.0) -> None:
    """Until the processes ``pids`` are gone (loky kills them; their job folders' locks go with them)."""
    from .watchdog import alive

    deadline = time.monotonic() + timeout
    while pids and time.monotonic() < deadline:
        pids = {p for p in pids if alive(p)}
        time.sleep(0.02)


def launch(launcher, job_overrides: Sequence[Sequence[str]], initial_job_idx: int):
    """Hydra's joblib launch, surviving a worker's death (the module's docstring)."""
    from hydra.core.singleton import Singleton
    from hydra.core.utils import configure_log, filter_overrides, setup_globals
    from hydra_plugins.hydra_joblib_launcher._core import process_joblib_cfg

    setup_globals()
    configure_log(launcher.config.hydra.hydra_logging, launcher.config.hydra.verbose)
    sweep_dir = Path(str(launcher.config.hydra.sweep.dir))
    sweep_dir.mkdir(parents=True, exist_ok=True)
    joblib_cfg = launcher.joblib
    joblib_cfg["backend"] = "loky"  # as Hydra's launcher: its threading backend cannot run Hydra jobs
    process_joblib_cfg(joblib_cfg)
    log.info("Joblib.Parallel(%s) is launching %d jobs", ",".join(f"{k}={v}" for k, v in joblib_cfg.items()),
             len(job_overrides))
    log.info("Launching jobs, sweep output dir : %s", sweep_dir)
    for i, overrides in enumerate(job_overrides):
        log.info("\t#%d : %s", i, " ".join(filter_overrides(overrides)))
    singleton_state = Singleton.get_state()
    pending = {initial_job_idx + i: list(o) for i, o in enumerate(job_overrides)}
    returns: dict[int, Any] = {}
    blind = 0  # worker deaths in a row that named no job
    with Interrupts() as interrupts:
        return _launch_all(launcher, pending, returns, blind, initial_job_idx, job_overrides, joblib_cfg,
                           singleton_state, interrupts)


class Interrupts:
    """The SIGINT and SIGTERM this process gets while the jobs run, noted before their own handlers run:
    a Ctrl-C to the terminal's process group also kills the workers, and the sweep must stop, not take
    their deaths for a lost worker and run their jobs again."""

    def __init__(self):
        self.seen: list[int] = []
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> "Interrupts":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.getsignal(sig)
                signal.signal(sig, self._note)
        return self

    def _note(self, signum, frame) -> None:
        self.seen.append(signum)
        previous = self._previous.get(signum)
        if callable(previous):
            previous(signum, frame)
        elif signum == signal.SIGINT:
            raise KeyboardInterrupt

    def check(self) -> None:
        """Stop the sweep as its signal says, if one came (else nothing)."""
        if signal.SIGINT in self.seen:
            raise KeyboardInterrupt
        if self.seen:  # what this process's own handler raises (dribble's SIGTERM: its Terminated)
            previous = self._previous.get(self.seen[0])
            if callable(previous):
                previous(self.seen[0], None)
            raise SystemExit(128 + self.seen[0])

    def __exit__(self, *exc) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)


def _launch_all(launcher, pending, returns, blind, initial_job_idx, job_overrides, joblib_cfg, singleton_state,
                interrupts: Interrupts):
    from joblib import Parallel, delayed
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    while pending:
        since, finished = time.time(), len(returns)
        calls = [delayed(_run)(idx, overrides, launcher.hydra_context, launcher.config, launcher.task_function,
                               singleton_state) for idx, overrides in pending.items()]
        try:
            with Deaths() as deaths:
                for idx, ret in Parallel(**{**joblib_cfg, "return_as": "generator_unordered"})(calls):
                    returns[idx] = ret
                    del pending[idx]
        except TerminatedWorkerError as e:
            interrupts.check()  # the workers died of this process's Ctrl-C or SIGTERM: the sweep stops
            started = {idx: w for idx in pending if (w := _worker(_job_dir(launcher, idx, pending[idx]), since))}
            dead = {pid: n for n, pid in reversed(list(enumerate(deaths.order)))}  # each PID's first death
            killed = [idx for idx, (pid, _) in started.items() if pid in dead]
            if killed:  # the job of the worker that died first (its latest, if it ran several)
                blind = 0
                first = min(dead[started[idx][0]] for idx in killed)
                culprits = [max((i for i in killed if dead[started[i][0]] == first), key=lambda i: started[i][1])]
            else:  # the worker died before it locked a job (or pidfds are missing): run the jobs again, but
                # after a second such death in a row with no job finished between, fail those that had started
                blind = blind + 1 if len(returns) == finished else 1
                culprits = (list(started) or list(pending)) if blind > 1 else []
            message = death_message(e)
            _wait_gone({pid for pid, _ in started.values()})
            for idx in culprits:
                returns[idx] = _failed(launcher, idx, pending.pop(idx), message)
            if pending:
                log.warning("a worker of the sweep died (%s): jobs %s run again (stopped with it, or not started)",
                            message, ", ".join(map(str, pending)))
    return [returns[initial_job_idx + i] for i in range(len(job_overrides))]
