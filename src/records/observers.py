"""The run-record observers named by ``observers`` (``file``, ``sql``, ``mongo``), built from the
merged config before Sacred starts. The file observer comes first, so its run id names the run
dir; ``sql`` (``sql_url``) and ``mongo`` (``mongo_url``) store the same run under a unique record
id kept in ``<run dir>/records.json`` (``run_record``). Each database is checked here, so a bad
URL, a missing driver or a database that does not answer ends with a one-line ConfigError and
no run dir. ``wandb`` sends the config and every scalar to Weights & Biases (``wandb_records``)."""
from __future__ import annotations

import importlib
import os
from typing import Any, Mapping

from sacred.observers import RunObserver

from ..errors import ConfigError
from .run_record import RunRecord
from .sacred_files import DurableFileStorageObserver

OBSERVERS = ("file", "sql", "mongo", "wandb")
# database observer -> (the top-level modules its records module imports, the pip extra providing them)
NEEDS = {"sql": (("sqlalchemy",), "SQLAlchemy"), "mongo": (("pymongo", "gridfs", "bson"), "pymongo"),
         "wandb": (("wandb",), "wandb")}


def run_root(cfg: Mapping[str, Any], env: str, alg: str) -> str:
    """``<local_results_path>/sacred/<env-config>/<config>``: the file observer's folder."""
    return os.path.join(str(cfg.get("local_results_path", "results")), "sacred", env, alg)


def observer_names(value: Any) -> list[str]:
    """``observers`` as a list: Sacred passes ``observers=[file,sql]`` on the command line as the
    string '[file,sql]' (not a Python literal), a single name as a string."""
    if isinstance(value, str):
        value = value.strip().removeprefix("[").removesuffix("]").split(",")
    return [str(n).strip().strip("'\"") for n in value or [] if str(n).strip()]


def check_names(cfg: Mapping[str, Any]) -> list[str]:
    """``observers`` as a list of known names, once each, ``file`` among them, each database
    observer with its URL set; else ConfigError."""
    names = observer_names(cfg.get("observers"))
    for i, name in enumerate(names):
        if name not in OBSERVERS:
            raise ConfigError(f"observers: unknown observer '{name}'; available: {', '.join(OBSERVERS)}")
        if name in names[:i]:
            raise ConfigError(f"observers: '{name}' is listed twice")
    if "file" not in names:
        raise ConfigError("observers: must include 'file' (checkpoints and resumes live in the run dir)")
    for name in ("sql", "mongo"):
        if name in names and not str(cfg.get(f"{name}_url") or "").strip():
            raise ConfigError(f"{name}_url: must be set for observers=[..., {name}]")
    return names


def records_module(name: str) -> Any:
    """``sql_records`` / ``mongo_records``, or ConfigError naming the package they need."""
    modules, package = NEEDS[name]
    try:
        return importlib.import_module(f"{__package__}.{name}_records")
    except ImportError as e:
        if (e.name or "").split(".")[0] not in modules:
            raise
        raise ConfigError(f"observers: '{name}' needs {package} (pip install 'decomarl[{name}]')") from None


def build_observers(cfg: Mapping[str, Any], root: str, resume_dir: str | None = None) -> list[RunObserver]:
    """One observer per name in ``observers``; ``resume_dir``: continue that run's records."""
    names = check_names(cfg)
    file_observer = DurableFileStorageObserver(root, resume_dir=resume_dir)
    record = RunRecord(file_observer, resume_dir)
    observers: list[RunObserver] = [file_observer]
    if "sql" in names:
        observers.append(records_module("sql").sql_observer(str(cfg["sql_url"]).strip(), record))
    if "mongo" in names:
        observers.append(records_module("mongo").mongo_observer(str(cfg["mongo_url"]).strip(), record))
    if "wandb" in names:  # wandb_project / _entity / _group / _mode; the W&B run id in <run dir>/wandb.json
        observers.append(records_module("wandb").wandb_observer(cfg, file_observer, resume_dir))
    return observers
