"""Entry point: ``python src/main.py --config=qmix --env-config=pistonball with key=value ...``.

The config is ``config/default.yaml`` <- ``config/envs/<env>.yaml`` <- ``config/algs/<alg>.yaml``
<- ``with`` overrides. It is validated in full before Sacred starts, so bad input ends with one
line on stderr, exit code 2, and no run directory written.
"""
from __future__ import annotations

import os
import sys
from typing import Any

import warnings

# Sacred imports pkg_resources, whose deprecation warning would break the one-line error contract
warnings.filterwarnings("ignore", message="pkg_resources is deprecated", category=UserWarning)

from sacred import SETTINGS, Experiment  # noqa: E402
from sacred.arg_parser import get_config_updates
from sacred.observers import FileStorageObserver
from sacred.utils import apply_backspaces_and_linefeeds

from decomarl.config_loader import ConfigError, build_config, layer_paths, load_layers
from decomarl.config_view import FrozenConfig
from decomarl.registry import RegistryError, load_components
from decomarl.validate import validate
from decomarl.run import run_experiment
from decomarl.utils.logging import Logger, console_logger

SETTINGS.CAPTURE_MODE = "sys"  # "fd" drops the tail of cout.txt under load


def split_argv(argv: list[str]) -> tuple[str, str, list[str], list[str]]:
    """-> (alg name, env name, sacred argv without our flags, the ``with`` updates)."""
    alg = env = ""
    rest: list[str] = []
    it = iter(argv)
    for a in it:
        if a.startswith("--config="):
            alg = a.split("=", 1)[1]
        elif a.startswith("--env-config="):
            env = a.split("=", 1)[1]
        elif a in ("--config", "--env-config"):
            value = next(it, "")
            alg, env = (value, env) if a == "--config" else (alg, value)
        else:
            rest.append(a)
    updates = rest[rest.index("with") + 1:] if "with" in rest else []
    return alg, env, rest, updates


def stem(name: str) -> str:
    return os.path.splitext(os.path.basename(name))[0]


def prepare(argv: list[str]) -> tuple[str, str, dict[str, Any], list[str]]:
    """Parse and validate everything; raises ConfigError / RegistryError / ValueError."""
    alg, env, rest, updates = split_argv(argv)
    overrides, named = get_config_updates(updates)
    if named:
        raise ConfigError(f"'{named[0]}': expected key=value after 'with'")
    flat = _flatten(overrides)
    cfg = build_config(alg, env, flat)
    load_components(cfg.get("plugins") or [])
    validate(cfg, alg_name=alg)
    return alg, env, load_layers(alg, env), rest


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def make_experiment(alg: str, env: str, layers: dict[str, Any]) -> Experiment:
    ex = Experiment("decomarl", save_git_info=False)
    ex.captured_out_filter = apply_backspaces_and_linefeeds
    ex.add_config(layers)
    ex.logger = console_logger()

    @ex.main
    def _main(_run, _config):  # noqa: ANN001 - Sacred injects these
        cfg = FrozenConfig(_config)
        run_dir = _run.observers[0].dir if _run.observers else None
        tb_dir = os.path.join(run_dir, "tb") if (run_dir and cfg.use_tensorboard) else None
        logger = Logger(console_logger(), _run, tb_dir)
        logger.console.info(f"run directory: {run_dir}")
        logger.console.info("config layers: " + " <- ".join(os.path.relpath(p) for p in layer_paths(alg, env)))
        return run_experiment(cfg, logger, run_dir)

    return ex


def main(argv: list[str]) -> int:
    try:
        alg, env, layers, rest = prepare(argv[1:])
    except (ConfigError, RegistryError, ValueError, FileNotFoundError) as e:
        print(f"decomarl: error: {e}", file=sys.stderr)
        return 2
    ex = make_experiment(alg, env, layers)
    results = layers.get("local_results_path", "results")
    overrides, _ = get_config_updates(split_argv(argv[1:])[3])
    results = overrides.get("local_results_path", results)
    ex.observers.append(FileStorageObserver(os.path.join(results, "sacred", stem(env), stem(alg))))
    run = ex.run_commandline([argv[0], *rest])
    return 0 if run is not None and run.status == "COMPLETED" else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
