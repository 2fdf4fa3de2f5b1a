"""Sacred's file observer with crash-safe writes, and the flush that the training loop calls.

Sacred's ``FileStorageObserver`` rewrites ``metrics.json`` and ``run.json`` in place, so a kill
during a write leaves an empty or cut file. Here each JSON file is written to a temporary file
and renamed over the old one. Sacred's 10-second heartbeat thread is turned off
(``SETTINGS.DEFAULT_BEAT_INTERVAL = 0`` in ``main.py``); the loop flushes instead at every log
interval, test and checkpoint (``flush_run``), from its own thread.

A run dir holds ``.reserve`` (``RESERVE_BYTES``) while the run lives: it is removed just before
the final status is written, so that a disk that filled up during the run still has room to mark
run.json FAILED / INTERRUPTED / COMPLETED.

With ``resume_dir`` the observer continues an existing run directory instead of making a new
one: ``metrics.json`` and ``cout.txt`` are appended to (Sacred's own file observer reads and
extends ``metrics.json``), ``run.json`` keeps the first start time and lists each resume.
"""
from __future__ import annotations

import json
import os
from typing import Any

from sacred.observers import FileStorageObserver
from sacred.serializer import flatten

from ..errors import ConfigError
from ..training.checkpoint import name_the_file
from .io_errors import cause, describe, run_io_error
from .run_dir_lock import LOCK_FILE, RunDirLock

RESERVE = ".reserve"
RESERVE_BYTES = 256 * 1024  # room for the final run.json (a failed run's holds its traceback)


def hold_reserve(run_dir: str) -> str:
    """Write ``<run_dir>/.reserve`` (incompressible bytes, synced to the disk); -> its path."""
    path = os.path.join(run_dir, RESERVE)
    try:
        with open(path, "wb") as f:
            f.write(os.urandom(RESERVE_BYTES))
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        _remove(path)
        raise ConfigError(f"local_results_path: cannot start a run in {run_dir}: cannot write {describe(e)}") from None
    return path


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except OSError:
        pass


class DurableFileStorageObserver(FileStorageObserver):
    def __init__(self, basedir: str, resume_dir: str | None = None, **kwargs: Any) -> None:
        super().__init__(basedir, **kwargs)
        self.resume_dir = os.path.abspath(resume_dir) if resume_dir else None
        self.previous: dict[str, Any] = {}
        # held from here (resume) or from the run dir's making to the run's final status
        self.lock: RunDirLock | None = RunDirLock(self.resume_dir) if self.resume_dir else None
        self.reserve: str | None = hold_reserve(self.resume_dir) if self.resume_dir else None

    def _make_run_dir(self, _id: Any) -> None:
        if self.resume_dir is None:
            super()._make_run_dir(_id)
            try:
                self.reserve = hold_reserve(self.dir)
                self.lock = RunDirLock(self.dir, key="local_results_path")
            except ConfigError:  # the disk filled up since the config check: take the empty run dir back
                for name in (RESERVE, LOCK_FILE):
                    _remove(os.path.join(self.dir, name))
                os.rmdir(self.dir)
                raise
            return
        self.dir = self.resume_dir
        with open(os.path.join(self.dir, "run.json")) as f:
            self.previous = json.load(f)

    def started_event(self, ex_info: Any, command: str, host_info: Any, start_time: Any, config: Any,
                      meta_info: Any, _id: Any) -> Any:
        # a copy: Sacred's file observer replaces ex_info["sources"] by its own copies' paths, which
        # the observers after it (sql, mongo) would then read as the sources' digests
        run_id = super().started_event(dict(ex_info), command, host_info, start_time, config, meta_info,
                                       os.path.basename(self.resume_dir) if self.resume_dir else _id)
        if self.resume_dir:
            prev = self.previous
            self.run_entry["start_time"] = prev.get("start_time", self.run_entry["start_time"])
            self.run_entry["resumes"] = [*prev.get("resumes", []),
                                         {"time": start_time.isoformat(), "after_status": prev.get("status"),
                                          "stopped": prev.get("stop_time") or prev.get("heartbeat"),
                                          "host": host_info.get("hostname")}]
            self.save_json(self.run_entry, "run.json")
        return run_id

    # --- writes the disk may refuse: kept as ``io_error`` (the loop's flush raises it as one line),
    # never Sacred's multi-line observer warning or traceback
    io_error: OSError | None = None  # the first write of a heartbeat the disk refused
    final_error: OSError | None = None  # the write of the final status (run.json) the disk refused

    def heartbeat_event(self, *args: Any, **kwargs: Any) -> None:
        self._keep(super().heartbeat_event, *args, **kwargs)

    def log_metrics(self, metrics_by_name: Any, info: Any) -> None:
        self._keep(self._log_metrics, metrics_by_name)

    def completed_event(self, *args: Any, **kwargs: Any) -> None:
        self._final(super().completed_event, *args, **kwargs)

    def interrupted_event(self, *args: Any, **kwargs: Any) -> None:
        self._final(super().interrupted_event, *args, **kwargs)

    def failed_event(self, *args: Any, **kwargs: Any) -> None:
        self._final(super().failed_event, *args, **kwargs)

    def _keep(self, write: Any, *args: Any, **kwargs: Any) -> None:
        if self.io_error is not None:
            return  # the run is ending on it
        try:
            write(*args, **kwargs)
        except OSError as e:
            self.io_error = e

    def _final(self, write: Any, *args: Any, **kwargs: Any) -> None:
        if self.reserve is not None:  # its room is for this write
            _remove(self.reserve)
            self.reserve = None
        try:
            if self.run_entry is not None:  # None: the run never started here (its dir could not be made)
                write(*args, **kwargs)
        except OSError as e:
            self.final_error = e
        finally:
            if self.lock is not None:
                self.lock.release()

    def _log_metrics(self, metrics_by_name: Any) -> None:
        """Sacred's ``log_metrics``, except that a metrics.json it cannot read is an error, never
        a reason to start it again empty."""
        path = os.path.join(self.dir, "metrics.json")
        saved: dict[str, Any] = {}
        if os.path.exists(path):
            with open(path) as f:
                saved = json.load(f)
        for name, new in metrics_by_name.items():
            m = saved.setdefault(name, {"values": [], "steps": [], "timestamps": []})
            m["values"] += new["values"]
            m["steps"] += new["steps"]
            m["timestamps"] += [ts.isoformat() for ts in new["timestamps"]]
        self.save_json(saved, "metrics.json")

    def save_json(self, obj: Any, filename: str) -> None:
        write_json(os.path.join(self.dir, filename), flatten(obj))


def write_json(path: str, obj: Any) -> None:
    """``obj`` to ``path`` whole or not at all: a temporary file, fsync, rename; a failed write
    leaves the old file and no temporary file behind."""
    tmp = f"{path}.tmp"
    try:
        with open(tmp, "w") as f:
            json.dump(obj, f, sort_keys=True, indent=2)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.remove(tmp)
        except OSError:
            pass
        name_the_file(e, tmp, path)
        raise


def trim_metrics(run_dir: str, t_env: int) -> int:
    """Drop the metric points logged after step ``t_env`` (a resumed run logs them again from its
    checkpoint); -> how many were dropped."""
    path = os.path.join(run_dir, "metrics.json")
    if not os.path.exists(path):
        return 0
    with open(path) as f:
        metrics = json.load(f)
    dropped = 0
    for m in metrics.values():
        keep = [i for i, s in enumerate(m["steps"]) if s <= t_env]
        dropped += len(m["steps"]) - len(keep)
        for k in ("steps", "values", "timestamps"):
            m[k] = [m[k][i] for i in keep]
    if dropped:
        write_json(path, metrics)
    return dropped


def flush_run(run: Any) -> None:
    """Send the metrics and captured output logged so far to the observers (Sacred's heartbeat);
    a write the disk refused ends the run (``RunIOError`` naming the file and the cause)."""
    run._emit_heartbeat()  # noqa: SLF001 - the public trigger is the timer thread this replaces
    for observer in run.observers:
        error = getattr(observer, "io_error", None)
        if error is not None:
            raise run_io_error(error, observer.dir)


def final_write_error(observers: Any) -> str:
    """``; run.json not updated: <cause>`` when the final status could not be written, else ''."""
    errors = [o.final_error for o in observers if getattr(o, "final_error", None) is not None]
    return f"; {os.path.basename(errors[0].filename or 'run.json')} not updated: {cause(errors[0])}" if errors else ""
