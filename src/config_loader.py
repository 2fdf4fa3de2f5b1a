"""Config layering and validation: default.yaml <- envs/<name>.yaml <- algs/<name>.yaml <- overrides.

Every key a run may set is declared in one of the three YAML files; an override of an
undeclared key, or of a value with the wrong type, is a ``ConfigError`` naming the key.
"""
from __future__ import annotations

import copy
import os
from typing import Any, Mapping

import yaml

CONFIG_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "config")


class ConfigError(ValueError):
    """Bad config input; its message is one line naming the key or file."""


def available(kind: str) -> list[str]:
    """Names of the YAML files in ``config/<kind>`` (``algs`` or ``envs``)."""
    folder = os.path.join(CONFIG_DIR, kind)
    return sorted(f[:-5] for f in os.listdir(folder) if f.endswith(".yaml"))


def read_yaml(path: str) -> dict[str, Any]:
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: invalid YAML ({str(e).splitlines()[0]})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return data


def resolve(kind: str, name: str, flag: str) -> str:
    """Path of a named config (``qmix``) or a YAML path given directly (``my/alg.yaml``)."""
    if not name:
        raise ConfigError(f"{flag} is required; available: {', '.join(available(kind))}")
    if name.endswith((".yaml", ".yml")) or os.sep in name:
        if not os.path.isfile(name):
            raise ConfigError(f"{flag}={name}: no such file")
        return name
    path = os.path.join(CONFIG_DIR, kind, f"{name}.yaml")
    if not os.path.isfile(path):
        raise ConfigError(f"{flag}={name}: unknown; available: {', '.join(available(kind))}")
    return path


def merge(base: dict[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive dict update (a copy); mappings merge, everything else replaces."""
    out = copy.deepcopy(base)
    for k, v in update.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_layers(alg: str, env: str) -> dict[str, Any]:
    """default <- env <- alg, all keys declared by one of the three."""
    cfg = read_yaml(os.path.join(CONFIG_DIR, "default.yaml"))
    cfg = merge(cfg, read_yaml(resolve("envs", env, "--env-config")))
    return merge(cfg, read_yaml(resolve("algs", alg, "--config")))


def _type_ok(default: Any, value: Any) -> bool:
    if default is None or value is None:
        return True
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(default, bool) and isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float))
    if isinstance(default, int):
        return isinstance(value, int)
    if isinstance(default, (list, tuple)):
        return isinstance(value, (list, tuple)) or isinstance(value, str)
    if isinstance(default, str):
        # a string key may also hold a list (e.g. agent_groups: shared | [[0], [1, 2]])
        return isinstance(value, (str, list, tuple))
    return isinstance(value, type(default))


def check_overrides(schema: Mapping[str, Any], updates: Mapping[str, Any], prefix: str = "") -> None:
    """Every override must name a declared key and keep its type."""
    for k, v in updates.items():
        key = f"{prefix}{k}"
        if k not in schema:
            raise ConfigError(f"{key}: unknown config key")
        d = schema[k]
        if isinstance(d, Mapping):
            if not isinstance(v, Mapping):
                raise ConfigError(f"{key}: expected a mapping, got {type(v).__name__} {v!r}")
            check_overrides(d, v, prefix=f"{key}.")
        elif not _type_ok(d, v):
            raise ConfigError(f"{key}: expected {type(d).__name__}, got {type(v).__name__} {v!r}")


def set_nested(cfg: dict[str, Any], dotted: str, value: Any) -> None:
    """``set_nested(c, "env_args.n_pistons", 5)``."""
    *path, last = dotted.split(".")
    node = cfg
    for p in path:
        node = node.setdefault(p, {})
    node[last] = value


def build_config(alg: str, env: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The merged, validated config dict (overrides may use dotted keys)."""
    cfg = load_layers(alg, env)
    nested: dict[str, Any] = {}
    for k, v in (overrides or {}).items():
        set_nested(nested, k, v)
    check_overrides({**cfg, "seed": 0}, nested)  # Sacred adds `seed` (random unless given)
    return merge(cfg, nested)
