"""Finding and reading run dirs for the tools (``decomarl.studies.plot``, ``decomarl.studies.summarise``,
``decomarl.studies.experiment``): one search, at any depth, and JSON reads that fail in one line.

A run dir is a folder holding ``metrics.json``; a path given is a run dir or a folder searched
recursively for them (not below a run dir). A file that is not text or not JSON is a
``RunFileError`` naming it; a JSON file a live run is rewriting (still invalid after a few
retries) is ``RunBeingWritten``, which the tools report and skip.
"""
from __future__ import annotations

import json
import os
import time
from typing import Any, Sequence


class RunFileError(Exception):
    """A path given to a tool, or a run file under it, cannot be read: one line naming it."""


class RunBeingWritten(Exception):
    """A run file stayed invalid JSON over every retry (Sacred rewrites it while a run is live)."""


def find_run_dirs(paths: Sequence[str]) -> list[str]:
    """Run dirs (holding metrics.json) at or below ``paths``, numeric ids in numeric order;
    RunFileError for a path that does not exist or is not a folder."""
    found: list[str] = []
    for p in paths:
        if not os.path.exists(p):
            raise RunFileError(f"{p}: no such run or folder")
        if not os.path.isdir(p):
            raise RunFileError(f"{p}: not a folder (give a run dir or a folder of runs)")
        for dirpath, dirnames, filenames in os.walk(p):
            if "metrics.json" in filenames:
                found.append(os.path.normpath(dirpath))
                dirnames.clear()
            else:
                dirnames.sort()
    key = lambda d: (os.path.dirname(d), int(os.path.basename(d)) if os.path.basename(d).isdigit() else -1, d)
    return sorted(dict.fromkeys(found), key=key)


def require_runs(paths: Sequence[str]) -> list[str]:
    """``find_run_dirs``, and RunFileError when there are none."""
    dirs = find_run_dirs(paths)
    if not dirs:
        raise RunFileError(f"no runs found under {' '.join(paths)} (no folder there holds a metrics.json)")
    return dirs


def read_json(path: str, tries: int = 5, wait_s: float = 0.2) -> Any:
    """``json.load`` that retries while a live run's file is half-written; a file that is not
    text (binary) or cannot be opened is a RunFileError."""
    for attempt in range(tries):
        try:
            with open(path, encoding="utf-8") as f:
                return json.load(f)
        except UnicodeDecodeError:
            raise RunFileError(f"{path}: not a text file (binary data at byte {_bad_byte(path)})") from None
        except OSError as e:
            raise RunFileError(f"{path}: unreadable ({e.strerror})") from None
        except json.JSONDecodeError:
            if attempt == tries - 1:
                raise RunBeingWritten(path) from None
            time.sleep(wait_s)


def _bad_byte(path: str) -> int:
    with open(path, "rb") as f:
        data = f.read()
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as e:
        return e.start
    return -1
