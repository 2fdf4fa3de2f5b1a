"""Sacred's file observer with crash-safe writes, and the flush that the training loop calls.

Sacred's ``FileStorageObserver`` rewrites ``metrics.json`` and ``run.json`` in place, so a kill
during a write leaves an empty or cut file. Here each JSON file is written to a temporary file
and renamed over the old one. Sacred's 10-second heartbeat thread is turned off
(``SETTINGS.DEFAULT_BEAT_INTERVAL = 0`` in ``main.py``); the loop flushes instead at every log
interval, test and checkpoint (``flush_run``), from its own thread.
"""
from __future__ import annotations

import json
import os
from typing import Any

from sacred.observers import FileStorageObserver
from sacred.serializer import flatten


class DurableFileStorageObserver(FileStorageObserver):
    def save_json(self, obj: Any, filename: str) -> None:
        path = os.path.join(self.dir, filename)
        tmp = f"{path}.tmp"
        with open(tmp, "w") as f:
            json.dump(flatten(obj), f, sort_keys=True, indent=2)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)


def flush_run(run: Any) -> None:
    """Send the metrics and captured output logged so far to the observers (Sacred's heartbeat)."""
    run._emit_heartbeat()  # noqa: SLF001 - the public trigger is the timer thread this replaces
