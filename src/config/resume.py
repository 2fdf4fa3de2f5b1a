"""The config of a resumed run (``with resume=<run dir>``): the run's own ``config.json``, seed
included, so the run goes on exactly as it started, whatever the YAML defaults are today.

The command line may change only what does not touch the maths (``MAY_CHANGE``: where and how
the run is recorded and tested, its length, its threads, its device; a new ``t_max`` leaves the
σ decay over the old one, which ``sigma_anneal_time: 0`` means); any other key it sets must equal the
run's own value, else a one-line ``ConfigError`` names the key. Keys added to the framework since
the run started take today's defaults (the caller is told which) unless the command line sets them.
"""
from __future__ import annotations

import json
import os
from typing import Any, Mapping

from .loader import ConfigError, build_config, command_line_values, flatten, schema

MAY_CHANGE = frozenset({
    "resume", "t_max", "use_tqdm", "use_tensorboard", "local_results_path", "observers", "sql_url", "mongo_url",
    "env_step_timeout", "env_processes", "save_model", "save_model_interval", "save_buffer", "log_interval", "keep_freed_memory",
    "torch_threads", "test_interval", "seeds_parallel",
    "device",  # another device: the same maths, other float rounding
})
# keys an older run's config.json may hold that no longer exist and never changed a run's maths
RETIRED = frozenset({"replica_update"})  # how several seeds in one process updated together


def saved_config(run_dir: str) -> dict[str, Any]:
    """The run's ``config.json`` (written by the file observer when the run started)."""
    path = os.path.join(run_dir, "config.json")
    try:
        with open(path) as f:
            cfg = json.load(f)
    except (OSError, ValueError) as e:
        raise ConfigError(f"resume={run_dir}: config.json unreadable ({e})") from None
    if not isinstance(cfg, dict) or "seed" not in cfg:
        raise ConfigError(f"resume={run_dir}: config.json holds no run config (no seed)")
    return cfg


def _stem(name: str) -> str:
    return os.path.splitext(os.path.basename(str(name)))[0]


def started_with(run_dir: str) -> tuple[str, str] | None:
    """The ``--config`` and ``--env-config`` a run started with: recorded in its info.json, or
    (runs from before that record) read off its place ``sacred/<env-config>/<config>/<id>``."""
    try:
        with open(os.path.join(run_dir, "info.json")) as f:
            info = json.load(f)
        return str(info["config"]), str(info["env_config"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    parts = os.path.abspath(run_dir).split(os.sep)
    return (parts[-2], parts[-3]) if len(parts) >= 4 and parts[-4] == "sacred" else None


def check_same_configs(run_dir: str, alg: str, env: str) -> None:
    """A run goes on with the config files it started with: ConfigError naming both otherwise."""
    started = started_with(run_dir)
    if started and (started[0], started[1]) != (_stem(alg), _stem(env)):
        raise ConfigError(f"resume={run_dir}: the run started with --config={started[0]} --env-config={started[1]}, "
                          f"this command gives --config={_stem(alg)} --env-config={_stem(env)}; a resumed run keeps "
                          f"its config (give the run's own)")


def resumed_config(alg: str, env: str, run_dir: str,
                   overrides: Mapping[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """-> (the merged config: the saved one with the command line's ``MAY_CHANGE`` keys, and
    the names of the keys the saved config lacks, which take today's defaults)."""
    check_same_configs(run_dir, alg, env)
    saved = {k: v for k, v in flatten(saved_config(run_dir)).items() if k not in RETIRED}
    sch = schema(alg, env)
    unknown = sorted(k for k in saved if k != "seed" and not sch.known(k))
    if unknown:
        raise ConfigError(f"resume={run_dir}: its config.json has keys that --config={_stem(alg)} "
                          f"--env-config={_stem(env)} does not know: {', '.join(unknown)}")
    cli = flatten(command_line_values(alg, env, overrides))
    for key, value in cli.items():
        if key not in MAY_CHANGE and _covered(key, saved) and saved.get(key) != value:
            raise ConfigError(f"resume={run_dir}: {key}={value!r} differs from the run's own {key} "
                              f"{saved.get(key)!r} (config.json); a resumed run keeps its config")
    # the command line may also set keys added since the run started (e.g. to keep its old behaviour)
    merged = {**saved, **{k: v for k, v in cli.items() if k in MAY_CHANGE or not _covered(k, saved)}}
    if merged.get("t_max") != saved.get("t_max") and saved.get("sigma_anneal_time") == 0:
        merged["sigma_anneal_time"] = saved["t_max"]  # σ went on decaying over the run's own t_max
    cfg = build_config(alg, env, merged)
    return cfg, sorted(k for k in flatten(cfg) if not _covered(k, merged))


def _covered(key: str, saved: Mapping[str, Any]) -> bool:
    """``key``, one of its parents (``mixer_args: null``) or one of its children is in ``saved``."""
    parts = key.split(".")
    return (any(".".join(parts[:i]) in saved for i in range(1, len(parts) + 1))
            or any(s.startswith(f"{key}.") for s in saved))


def finished_at(run_dir: str, t_max: int) -> int | None:
    """The run's final t_env when it COMPLETED at or past ``t_max`` (nothing left to train), else None."""
    try:
        with open(os.path.join(run_dir, "run.json")) as f:
            run = json.load(f)
    except (OSError, ValueError):
        return None
    result = run.get("result") if isinstance(run.get("result"), dict) else {}
    t_env = result.get("t_env")
    if run.get("status") != "COMPLETED" or not isinstance(t_env, (int, float)):
        return None
    return int(t_env) if t_env >= t_max else None
