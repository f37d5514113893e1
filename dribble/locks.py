"""Exclusive locks on a sweep folder and on a job folder, so two commands never write one folder;
and :func:`waiting`, a lock the processes of one sweep take in turn (a tracker's shared store).

``fcntl.flock`` on ``FOLDER/.dribble.lock``: the kernel drops the lock when its holder exits,
however it exits (a crash or ``kill -9`` leaves no stale lock), and the holder's PID is written into
the file for the error message. flock is local to one machine's kernel; on NFS it is emulated with
byte-range locks (Linux >= 2.6.12), which work across clients only where the server runs a lock
manager, so a sweep folder shared by several machines needs one command at a time (docs/scaling.md).
"""
from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

LOCK_NAME = ".dribble.lock"
_HELD: dict[Path, int] = {}  # folders this process holds by hold(): locked() inside them takes nothing more


class LockedError(RuntimeError):
    """The folder is locked by another process."""


def acquire(folder: Path, what: str = "folder") -> int:
    """Lock ``folder`` (created if needed) or raise :class:`LockedError` at once; returns the lock's fd."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        try:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        finally:
            os.close(fd)
        raise LockedError(f"{what} {folder} is in use by another dribble process (PID {holder}); wait until it "
                          "ends or write elsewhere") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def release(fd: int | None) -> None:
    if fd is None:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextmanager
def locked(folder: Path, what: str = "folder"):
    if Path(folder).resolve() in _HELD:  # this process holds it already (hold): it stays held
        yield
        return
    fd = acquire(folder, what)
    try:
        yield
    finally:
        release(fd)


def hold(folder: Path, what: str = "folder") -> None:
    """Lock ``folder`` until :func:`let_go` (or this process's end), :class:`LockedError` if another holds it."""
    key = Path(folder).resolve()
    if key not in _HELD:
        _HELD[key] = acquire(folder, what)


def let_go(folder: Path) -> None:
    release(_HELD.pop(Path(folder).resolve(), None))


@contextmanager
def waiting(path: Path):
    """An exclusive lock on the file ``path``, waited for: the jobs of one sweep take it in turn."""
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
