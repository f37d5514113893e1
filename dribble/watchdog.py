"""A launcher's worker stops when its launcher dies.

A joblib (loky) or submitit-local worker is a process of its own: when the launching process is
killed (``kill -9``, the OOM killer), nothing tells the worker, which would finish its job, hold
its job folder's lock meanwhile, and stay for minutes (an immediate re-run then fails on those
locks). The launching process records itself in the environment its workers inherit
(:func:`mark_launcher`); a worker on the same machine watches it (:func:`watch_launcher`) and exits
within a second of its death. The kernel then drops the worker's locks, and the re-run resumes.
"""
from __future__ import annotations

import logging
import os
import socket
import threading
import time
from pathlib import Path

log = logging.getLogger("dribble")
LAUNCHER = "DRIBBLE_LAUNCHER"  # "HOST:PID" of the sweep's launching process
EXIT_STATUS = 137  # as a process killed with the launcher would have ended
_watching = False


def mark_launcher() -> None:
    """In the launching process: name it to the workers it starts (their environment is a copy of ours)."""
    os.environ[LAUNCHER] = f"{socket.gethostname()}:{os.getpid()}"


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True  # no /proc: os.kill said it exists


def children() -> list[int]:
    """PIDs of this process's children (a launcher's workers; Linux: /proc)."""
    try:
        found = set()
        for task_dir in Path(f"/proc/{os.getpid()}/task").iterdir():
            found |= {int(p) for p in (task_dir / "children").read_text().split()}
        return sorted(found)
    except OSError:
        return []


def watch_launcher(interval: float = 0.5) -> bool:
    """In a worker of a launcher on this machine: exit when the launcher is gone. Whether it watches."""
    global _watching
    host, _, pid = os.environ.get(LAUNCHER, "").rpartition(":")
    if _watching or not pid.isdigit() or int(pid) == os.getpid() or host != socket.gethostname():
        return _watching
    launcher, parent = int(pid), os.getppid()

    def watch() -> None:
        while alive(launcher) and not (parent == launcher and os.getppid() != parent):
            time.sleep(interval)
        log.error("the sweep's launching process (PID %d) is gone: this worker (PID %d) stops; rerun the same "
                  "command to resume", launcher, os.getpid())
        logging.shutdown()
        os._exit(EXIT_STATUS)

    threading.Thread(target=watch, name="dribble-launcher-watch", daemon=True).start()
    _watching = True
    return True
