"""Sacred's file observer with crash-safe writes, and the flush that the training loop calls.

Sacred's ``FileStorageObserver`` rewrites ``metrics.json`` and ``run.json`` in place, so a kill
during a write leaves an empty or cut file. Here each JSON file is written to a temporary file
and renamed over the old one. Sacred's 10-second heartbeat thread is turned off
(``SETTINGS.DEFAULT_BEAT_INTERVAL = 0`` in ``main.py``); the loop flushes instead at every log
interval, test and checkpoint (``flush_run``), from its own thread.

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


class DurableFileStorageObserver(FileStorageObserver):
    def __init__(self, basedir: str, resume_dir: str | None = None, **kwargs: Any) -> None:
        super().__init__(basedir, **kwargs)
        self.resume_dir = os.path.abspath(resume_dir) if resume_dir else None
        self.previous: dict[str, Any] = {}

    def _make_run_dir(self, _id: Any) -> None:
        if self.resume_dir is None:
            super()._make_run_dir(_id)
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

    def save_json(self, obj: Any, filename: str) -> None:
        path = os.path.join(self.dir, filename)
        tmp = f"{path}.tmp"
        with open(tmp, "w") as f:
            json.dump(flatten(obj), f, sort_keys=True, indent=2)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)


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
        tmp = f"{path}.tmp"
        with open(tmp, "w") as f:
            json.dump(metrics, f, sort_keys=True, indent=2)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    return dropped


def flush_run(run: Any) -> None:
    """Send the metrics and captured output logged so far to the observers (Sacred's heartbeat)."""
    run._emit_heartbeat()  # noqa: SLF001 - the public trigger is the timer thread this replaces
