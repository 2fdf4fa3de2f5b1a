"""Config layering and validation:
default.yaml <- envs/<env>.yaml <- algs/<alg>.yaml [<- algs/<alg>/<env>.yaml] <- overrides.

``algs/<alg>/<env>.yaml``, when it exists, holds an algorithm's settings tuned for one env (the
thesis tuned per task: the alg YAML holds its continuous-Pistonball settings, and e.g.
``algs/jad3/swimmer_10x2.yaml`` its ManyAgent-Swimmer groups). Every key a run may set is
declared in default/env/alg YAML; the tuned layer and the overrides may only change declared
keys, keeping their types, else a ``ConfigError`` names the key (and file).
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


def tuned_path(alg: str, env: str) -> str | None:
    """``config/algs/<alg>/<env>.yaml`` if both are given by name and the file exists."""
    if not alg or not env or any(n.endswith((".yaml", ".yml")) or os.sep in n for n in (alg, env)):
        return None
    path = os.path.join(CONFIG_DIR, "algs", alg, f"{env}.yaml")
    return path if os.path.isfile(path) else None


def layer_paths(alg: str, env: str) -> list[str]:
    """The YAML files ``load_layers`` merges, in order (for the run log)."""
    paths = [os.path.join(CONFIG_DIR, "default.yaml"), resolve("envs", env, "--env-config"),
             resolve("algs", alg, "--config")]
    tuned = tuned_path(alg, env)
    return paths + ([tuned] if tuned else [])


def load_layers(alg: str, env: str) -> dict[str, Any]:
    """default <- env <- alg (all keys declared by one of the three) <- the alg's tuning for env."""
    default, env_path, alg_path, *tuned = layer_paths(alg, env)
    cfg: dict[str, Any] = {}
    for path in (default, env_path, alg_path):
        cfg = merge(cfg, read_yaml(path))
    for path in tuned:  # may only change keys the three above declare
        layer = read_yaml(path)
        try:
            check_overrides(cfg, layer)
        except ConfigError as e:
            raise ConfigError(f"{path}: {e}") from None
        cfg = merge(cfg, layer)
    return cfg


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
