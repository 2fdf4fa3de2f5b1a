"""The run-record observers named by ``observers`` (``file``, ``sql``, ``mongo``), built from the
merged config. The file observer comes first, so its run id names the run."""
from __future__ import annotations

import os
from typing import Any, Mapping

from sacred.observers import RunObserver

from ..config_loader import ConfigError
from .sacred_files import DurableFileStorageObserver


def run_root(cfg: Mapping[str, Any], env: str, alg: str) -> str:
    """``<local_results_path>/sacred/<env-config>/<config>``: the file observer's folder."""
    return os.path.join(str(cfg.get("local_results_path", "results")), "sacred", env, alg)


def build_observers(cfg: Mapping[str, Any], root: str, resume_dir: str | None = None) -> list[RunObserver]:
    """One observer per name in ``observers``; ``resume_dir``: continue that run's record."""
    names = list(cfg.get("observers") or [])
    unknown = [n for n in names if n not in ("file",)]
    if unknown:
        raise ConfigError(f"observers: unknown observer '{unknown[0]}'; available: file")
    if "file" not in names:
        raise ConfigError("observers: must include 'file' (checkpoints and resumes live in the run dir)")
    return [DurableFileStorageObserver(root, resume_dir=resume_dir)]
