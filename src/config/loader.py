"""Config layering and validation:
default.yaml <- envs/<env>.yaml <- algs/<alg>.yaml [<- algs/<alg>/<env>.yaml] <- overrides.

Any of these YAML files may name the files it builds on (``extends: facmac`` or
``extends: [pistonball, eight_envs]``): those are merged first, in the order given, each with its
own bases before it (a file reached twice is merged once, at its first place). A name is looked up
beside the file, then in ``config/<kind>/`` and then in ``config/profiles/`` (shared settings that
are not a runnable alg or env themselves, e.g. ``profiles/mamujoco.yaml``).

``algs/<alg>/<env>.yaml``, when it exists, holds an algorithm's settings tuned for one env (the
thesis tuned per task: the alg YAML holds its continuous-Pistonball settings, and e.g.
``algs/jad3/swimmer_10x2.yaml`` its ManyAgent-Swimmer groups). Every key a run may set is
declared, with its type and range, in a spec comment of default/env/alg YAML (``config_schema``);
the tuned layer and the overrides may only change declared keys, and the merged config is checked
against every spec, else a ``ConfigError`` names the key (and file).
"""
from __future__ import annotations

import copy
import os
from typing import Any, Mapping

import yaml

from .schema import KeySpec, Range, Schema, SchemaError, schema_of
from ..errors import ConfigError  # noqa: F401 - raised here, and imported from here by callers

CONFIG_DIR = os.path.dirname(os.path.abspath(__file__))


def available(kind: str) -> list[str]:
    """Names of the YAML files in ``config/<kind>`` (``algs``, ``envs`` or ``profiles``)."""
    folder = os.path.join(CONFIG_DIR, kind)
    return sorted(f[:-5] for f in os.listdir(folder) if f.endswith(".yaml"))


def read_yaml(path: str) -> dict[str, Any]:
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: invalid YAML ({str(e).splitlines()[0]})") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not a text file (binary data at byte {e.start})") from None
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


def bases(path: str) -> list[str]:
    """The names ``path`` extends: ``extends: a`` or ``extends: [a, b]``."""
    base = read_yaml(path).get("extends")
    if base is None:
        return []
    names = [base] if isinstance(base, str) else base
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise ConfigError(f"{path}: extends: expected a config name or a list of names, got {base!r}")
    return names


def find_base(kind: str, name: str, path: str) -> str:
    """The file ``extends: name`` in ``path`` means: beside ``path``, else in ``config/<kind>``, else
    in ``config/profiles``."""
    if name.endswith((".yaml", ".yml")) or os.sep in name:
        return resolve(kind, name, f"{path}: extends")
    places = [os.path.dirname(os.path.abspath(path)), os.path.join(CONFIG_DIR, kind),
              os.path.join(CONFIG_DIR, "profiles")]
    for folder in places:
        candidate = os.path.join(folder, f"{name}.yaml")
        if os.path.isfile(candidate) and os.path.abspath(candidate) != os.path.abspath(path):
            return candidate
    raise ConfigError(f"{path}: extends: {name}: no {name}.yaml beside it, in config/{kind} or in config/profiles")


def chain(kind: str, path: str) -> list[str]:
    """``path`` and the files it extends (recursively), bases first, each file once."""
    out: list[str] = []

    def visit(p: str, stack: list[str]) -> None:
        if p in stack:
            raise ConfigError(f"{p}: 'extends' forms a cycle ({' -> '.join(stack + [p])})")
        if p in out:
            return
        for name in bases(p):
            visit(find_base(kind, name, p), stack + [p])
        out.append(p)

    visit(path, [])
    return out


def alg_chain(alg_path: str) -> list[str]:
    """The alg YAML and the ones it ``extends``, base first."""
    return chain("algs", alg_path)


def tuned_layers(alg: str, env: str) -> list[str]:
    """The tuned file ``algs/<alg>/<env>.yaml`` and what it extends (they may only change keys)."""
    tuned = tuned_path(alg, env)
    return chain("algs", tuned) if tuned else []


def declaring_layers(alg: str, env: str) -> list[str]:
    """The layers that may declare keys: default, the env chain and the alg chain."""
    return [os.path.join(CONFIG_DIR, "default.yaml"), *chain("envs", resolve("envs", env, "--env-config")),
            *alg_chain(resolve("algs", alg, "--config"))]


def layer_paths(alg: str, env: str) -> list[str]:
    """The YAML files ``load_layers`` merges, in order (for the run log)."""
    return declaring_layers(alg, env) + tuned_layers(alg, env)


def schema(alg: str, env: str) -> Schema:
    """The key specs of this alg x env (``config_schema``); a malformed spec is a ``ConfigError``."""
    try:
        return schema_of(declaring_layers(alg, env))
    except SchemaError as e:
        raise ConfigError(str(e)) from None


def load_layers(alg: str, env: str) -> dict[str, Any]:
    """default <- env chain <- alg chain (each key declared, with its spec, by one of these) <- the
    alg's tuning for env and its bases (which may only change declared keys)."""
    sch = schema(alg, env)
    tuned = tuned_layers(alg, env)
    cfg: dict[str, Any] = {}
    for path in layer_paths(alg, env):
        layer = read_yaml(path)
        layer.pop("extends", None)  # already followed: ``layer_paths`` lists the bases before this file
        if path in tuned:
            unknown = [k for k in _dotted(layer) if not sch.known(k)]
            if unknown:
                raise ConfigError(f"{path}: {unknown[0]}: unknown config key")
        try:
            sch.check(layer, partial=True)
        except ValueError as e:
            raise ConfigError(f"{path}: {e}") from None
        cfg = merge(cfg, layer)
    return cfg


def _dotted(d: Mapping[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        out.append(f"{prefix}{k}")
        if isinstance(v, Mapping):
            out += _dotted(v, f"{prefix}{k}.")
    return out


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"env_args": {"n_pistons": 5}}`` -> ``{"env_args.n_pistons": 5}`` (an empty mapping stays a value)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping) and v:
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def set_nested(cfg: dict[str, Any], dotted: str, value: Any) -> None:
    """``set_nested(c, "env_args.n_pistons", 5)``."""
    *path, last = dotted.split(".")
    node = cfg
    for p in path:
        node = node.setdefault(p, {})
    node[last] = value


SEED = KeySpec("seed", "int", range=Range(0, 2 ** 32 - 1, False, False), doc="Sacred's run seed")


def command_line_values(alg: str, env: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Overrides (flat dotted keys or nested) with what Sacred's parser leaves as strings read as the
    key's type says: a ``strs`` value written ``[a,b]`` becomes ``["a", "b"]``, a ``bool`` written
    ``true`` / ``false`` (any case) becomes True / False, and YAML's ``null`` / ``~`` (any case)
    becomes None for a nullable key that is not a string (``with test_seed=null``)."""
    sch = schema(alg, env)

    def fix(key: str, v: Any) -> Any:
        if isinstance(v, Mapping) and v:
            return {k: fix(f"{key}.{k}", x) for k, x in v.items()}
        spec = sch.specs.get(key)
        if spec is None or not isinstance(v, str):
            return v
        if spec.type == "strs" and v.startswith("[") and v.endswith("]"):
            return [x.strip().strip("'\"") for x in v[1:-1].split(",") if x.strip()]
        if spec.type == "bool" and v.lower() in ("true", "false"):
            return v.lower() == "true"
        if spec.nullable and spec.type != "str" and not spec.choices and v.lower() in ("null", "~"):
            return None
        return v

    return {k: fix(k, v) for k, v in overrides.items()}


def build_config(alg: str, env: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The merged config dict, every key checked against its spec (type and range); overrides
    may use dotted keys. Sacred adds ``seed`` (random unless given)."""
    sch = schema(alg, env)
    cfg = load_layers(alg, env)
    nested: dict[str, Any] = {}
    for k, v in command_line_values(alg, env, overrides or {}).items():
        if k == "seed":
            _check(SEED, v)
            continue
        if not sch.known(k):
            raise ConfigError(f"{k}: unknown config key")
        set_nested(nested, k, v)
    cfg = merge(cfg, nested)
    try:
        sch.check(cfg)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    if overrides and "seed" in overrides:
        cfg["seed"] = overrides["seed"]
    return cfg


def _check(spec: KeySpec, value: Any) -> None:
    try:
        spec.check(value)
    except ValueError as e:
        raise ConfigError(str(e)) from None
