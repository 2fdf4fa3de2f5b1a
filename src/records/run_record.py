"""The id under which the ``sql`` and ``mongo`` observers store a run, kept in the run dir.

The file observer names the run dir by number (1, 2, ...), which repeats across results folders
and hosts, so the database records use their own id: 24 hex digits of a uuid4 (Sacred's SQL
``run_id`` column holds 24 characters). It is written to ``<run dir>/records.json`` when the run
starts; ``resume=<run dir>`` reads it back, so the resumed run continues the same records.
"""
from __future__ import annotations

import json
import os
import uuid
from typing import Any, Mapping

from sacred.observers.file_storage import DEFAULT_FILE_STORAGE_PRIORITY

from ..errors import ConfigError

RECORDS_FILE = "records.json"
ID_LENGTH = 24
# Sacred starts observers in order of falling priority and the first one names the run: the file
# observer (FileStorageObserver's default priority) goes first, the database observers after it.
RECORD_PRIORITY = DEFAULT_FILE_STORAGE_PRIORITY - 10


def read_records(run_dir: str) -> dict[str, Any]:
    """``<run dir>/records.json``, or {} where the run had no database observer."""
    path = os.path.join(run_dir, RECORDS_FILE)
    if not os.path.exists(path):
        return {}
    try:
        with open(path) as f:
            records = json.load(f)
        if not isinstance(records, dict) or not isinstance(records.get("id"), str):
            raise ValueError("no record id")
    except (OSError, ValueError) as e:
        raise ConfigError(f"resume={run_dir}: {RECORDS_FILE} unreadable ({e})") from None
    return records


class RunRecord:
    """The database id of one run and where its records are (``stores``: observer name -> URL
    without password), shared by the database observers; ``run_dir`` is the file observer's."""

    def __init__(self, file_observer: Any, resume_dir: str | None = None) -> None:
        self.file_observer = file_observer
        previous = read_records(resume_dir) if resume_dir else {}
        self.id: str = previous.get("id") or uuid.uuid4().hex[:ID_LENGTH]
        self.stores: dict[str, str] = dict(previous.get("stores", {}))

    @property
    def run_dir(self) -> str:
        return os.path.abspath(self.file_observer.dir)

    def save(self) -> None:
        """Write ``records.json`` into the run dir (made by the file observer, which starts first)."""
        path = os.path.join(self.run_dir, RECORDS_FILE)
        tmp = f"{path}.tmp"
        with open(tmp, "w") as f:
            json.dump({"id": self.id, "stores": self.stores}, f, sort_keys=True, indent=2)
        os.replace(tmp, path)


def superseded(metrics_by_name: Mapping[str, Mapping[str, list]], done: set[str]) -> dict[str, int]:
    """For a continued record: ``{metric: first new step}`` of the metrics not cut back yet (their
    stored points from that step on were logged after the checkpoint and are logged again);
    marks them in ``done``."""
    out = {}
    for name, series in metrics_by_name.items():
        if name not in done and series["steps"]:
            out[name] = int(min(series["steps"]))
            done.add(name)
    return out


def with_run_dir(info: Mapping[str, Any], record: RunRecord, **extra: Any) -> dict[str, Any]:
    """Sacred's run ``info`` as the database observers store it: with the run dir (and ``extra``)."""
    return {**info, "run_dir": record.run_dir, **extra}
