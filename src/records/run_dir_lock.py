"""One process at a time per run dir: an advisory lock (``fcntl.flock``) on ``<run dir>/.lock``,
held from the moment the run dir is made (or taken up by ``resume``) to the run's final status.

The file holds the holder's pid, so a second process that would write into the run (``resume=``
of a run still training) is refused in one line naming it. The kernel drops the lock when its
process ends, however it ends (``kill -9`` included), so a stale lock never blocks a resume.
"""
from __future__ import annotations

import fcntl
import os
from typing import IO

from ..config.loader import ConfigError
from .io_errors import describe

LOCK_FILE = ".lock"


def _holder_pid(f: IO[str]) -> str:
    f.seek(0)
    return f.read().strip() or "?"


def refuse_if_locked(run_dir: str, key: str = "resume") -> None:
    """ConfigError naming the pid when another process holds ``run_dir``'s lock (writes nothing)."""
    path = os.path.join(run_dir, LOCK_FILE)
    try:
        f = open(path)
    except OSError:
        return  # no lock file: a run from before the lock, or one that never started
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"{key}={run_dir}: the run is in use by process {_holder_pid(f)} (it holds {path}); "
                              f"wait for it to end or stop it first") from None
        fcntl.flock(f, fcntl.LOCK_UN)


class RunDirLock:
    """The lock of one run dir, held by this process until ``release()``."""

    def __init__(self, run_dir: str, key: str = "resume") -> None:
        self.path = os.path.join(run_dir, LOCK_FILE)
        try:
            open(self.path, "a").close()
            # held read-only: no file of the run stays open for writing (a file system with one
            # cannot be remounted read-only, and a full disk would have nothing to do with it)
            self.file: IO[str] | None = open(self.path)
        except OSError as e:
            raise ConfigError(f"{key}={run_dir}: cannot write {describe(e)}") from None
        try:
            fcntl.flock(self.file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _holder_pid(self.file)
            self.release()
            raise ConfigError(f"{key}={run_dir}: the run is in use by process {pid} (it holds {self.path}); "
                              f"wait for it to end or stop it first") from None
        try:
            with open(self.path, "w") as f:  # the holder's pid, for the message above
                f.write(f"{os.getpid()}\n")
        except OSError as e:
            self.release()
            raise ConfigError(f"{key}={run_dir}: cannot write {describe(e)}") from None

    def release(self) -> None:
        if self.file is not None:
            self.file.close()  # closing the file drops the lock
            self.file = None
