"""Entry point: ``python src/main.py --config=qmix --env-config=pistonball with key=value ...``.

The config is ``config/default.yaml`` <- ``config/envs/<env>.yaml`` <- ``config/algs/<alg>.yaml``
<- ``with`` overrides. It is validated in full before Sacred starts (every key's type and range,
the components, the env, the checkpoint to load, the results folder), so bad input ends with one
line on stderr, exit code 2, and no run directory written. A run that fails (a non-finite loss, a
dead env worker, ...) ends with one line and exit code 1 (status FAILED, the traceback in
run.json); SIGTERM / SIGINT end it with a checkpoint, status INTERRUPTED and exit code 128 + signal.
"""
from __future__ import annotations

import copy
import os
import signal
import sys
from typing import Any, Callable

import warnings

# Sacred imports pkg_resources, whose deprecation warning would break the one-line error contract
warnings.filterwarnings("ignore", message="pkg_resources is deprecated", category=UserWarning)

from docopt import docopt  # noqa: E402 - Sacred's own command-line parser
from sacred import SETTINGS, Experiment  # noqa: E402
from sacred.arg_parser import get_config_updates
from sacred.utils import SacredError, apply_backspaces_and_linefeeds, ensure_wellformed_argv, format_sacred_error

from decomarl.config.loader import ConfigError, command_line_values, build_config, flatten, layer_paths, load_layers
from decomarl.config.view import FrozenConfig
from decomarl.errors import RunError, RunInterrupted, RunIOError
from decomarl.registry import RegistryError, load_components
from decomarl.config.resume import finished_at, resumed_config
from decomarl.config.validate import check_resume_alone, check_resume_dir, validate
from decomarl.training.seeds import SeedRunner, seed_runs
from decomarl.training.trainer import train_run
from decomarl.records.logging import Logger, console_logger
from decomarl.records.observers import build_observers, run_root
from decomarl.records.run_dir_file import RUN_DIR_FILE, record_run_dir
from decomarl.records.io_errors import is_disk_error, run_io_error
from decomarl.records.sacred_files import final_write_error, flush_run

SETTINGS.CAPTURE_MODE = "sys"  # "fd" drops the tail of cout.txt under load
SETTINGS.DEFAULT_BEAT_INTERVAL = 0  # no heartbeat thread: the loop flushes at log intervals (flush_run)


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


def prepare(argv: list[str], here: bool = True) -> tuple[str, str, dict[str, Any], list[str], dict[str, Any]]:
    """Parse and validate everything; raises ConfigError / RegistryError / ValueError.
    -> (alg, env, config layers for Sacred, Sacred argv, the merged config)."""
    alg, env, rest, updates = split_argv(argv)
    overrides, named = get_config_updates(updates)
    if named:
        raise ConfigError(f"'{named[0]}': expected key=value after 'with'")
    flat = flatten(overrides)
    cfg = build_config(alg, env, flat)
    members = [cfg]
    if cfg.get("resume"):  # each run's own config.json, seed included
        check_resume_alone(cfg)
        members = []
        for run_dir in resume_dirs(cfg["resume"]):
            check_resume_dir(run_dir)
            member, added = resumed_config(alg, env, run_dir, {**flat, "resume": run_dir})
            done = finished_at(run_dir, int(member["t_max"]))
            if done is not None:
                raise NothingToResume(f"resume={run_dir}: the run COMPLETED at t_env {done} (t_max "
                                      f"{member['t_max']}); nothing to do, nothing written (raise t_max to train on)")
            members.append(member)
        if added:
            console_logger().warning("resume: keys added since this run started take today's defaults: "
                                     + ", ".join(f"{k}={v!r}" for k, v in flatten(member).items() if k in added))
    if len(members) > 1 or str(cfg.get("resume") or "").strip().startswith("["):  # a list: each dir its own run
        cfg = {**members[0], "resume": [m["resume"] for m in members]}
    else:
        cfg = members[0]
    load_components(cfg.get("plugins") or [])
    for member in members:
        validate(member, alg_name=alg, here=here, given=flat, files=layer_paths(alg, env))
    return alg, env, load_layers(alg, env), rest, cfg


class NothingToResume(Exception):
    """``resume`` of a run that already completed its ``t_max``: said in one line, exit 0."""


def with_new_keys(layers: dict[str, Any], cfg: dict[str, Any]) -> dict[str, Any]:
    """``layers`` plus every key of the merged config ``cfg`` that no layer has, e.g. ``with
    env_args.kwargs.n_walkers=3`` under a YAML ``kwargs: null``: Sacred changes keys its config
    has but refuses to add one (ConfigAddedError), so it gets them with their values up front."""
    out = copy.deepcopy(layers)

    def fill(dst: dict[str, Any], src: dict[str, Any]) -> None:
        for k, v in src.items():
            if isinstance(v, dict) and isinstance(dst.get(k), dict):
                fill(dst[k], v)
            elif k not in dst or (dst[k] is None and isinstance(v, dict)):
                dst[k] = copy.deepcopy(v)

    fill(out, cfg)
    return out


Body = Callable[[FrozenConfig, Logger, "str | None"], dict]


def make_experiment(alg: str, env: str, layers: dict[str, Any], body: Body = train_run) -> Experiment:
    """The Sacred experiment of one run: its main function trains with ``body(cfg, logger, run dir)``."""
    ex = Experiment("decomarl", save_git_info=False)
    ex.captured_out_filter = apply_backspaces_and_linefeeds
    ex.add_config(layers)
    ex.logger = console_logger()

    @ex.main
    def _main(_run, _config):  # noqa: ANN001 - Sacred injects these
        cfg = FrozenConfig(_config)
        run_dir = _run.observers[0].dir if _run.observers else None
        _run.info.update(config=stem(alg), env_config=stem(env))  # info.json: what a resume must repeat
        tb_dir = os.path.join(run_dir, "tb") if (run_dir and cfg.use_tensorboard) else None
        logger = Logger(console_logger(), _run, tb_dir, flush=lambda: flush_run(_run))
        logger.console.info(f"run directory: {run_dir}" + (" (resumed)" if cfg.resume else ""))
        if run_dir and os.environ.get(RUN_DIR_FILE):
            record_run_dir(os.environ[RUN_DIR_FILE], run_dir)
        logger.console.info("config layers: " + " <- ".join(os.path.relpath(p) for p in layer_paths(alg, env)))
        ended = False  # the body returned: a failed last flush then fails the run
        try:
            result = body(cfg, logger, run_dir)
            if logger.io_error is not None:  # a TensorBoard write refused after the loop's last flush
                raise logger.io_error
            ended = True
            return result
        except RunError as e:
            logger.console.error(str(e))  # into cout.txt too
            raise
        except OSError as e:
            if not is_disk_error(e):
                raise
            error = run_io_error(e, run_dir)
            logger.console.error(str(error))
            raise error from e
        finally:
            try:
                flush_run(_run)
            except RunIOError:
                if ended:
                    raise

    return ex


def run_sacred(ex: Experiment, argv: list[str], normalise: Callable[[dict], dict] = dict) -> int:
    """Sacred's ``run_commandline`` with one-line errors: a ``RunError`` prints its message (the
    traceback is in run.json), an interrupt its signal; anything else is a bug and shows its traceback.
    ``normalise``: applied to the parsed ``with`` updates (``[a,b]`` lists, as the config check read them)."""
    argv = ensure_wellformed_argv(argv)
    short_usage, _, internal_usage = ex.get_usage()
    args = docopt(internal_usage, [str(a) for a in argv[1:]], default_help=False)
    config_updates, named_configs = get_config_updates(args["UPDATE"])
    config_updates = normalise(config_updates)
    try:
        signal.signal(signal.SIGTERM, _stopped_early)  # the trainer installs its own once training starts
        run = ex.run(args.get("COMMAND") or ex.default_command, config_updates, named_configs, info={},
                     meta_info={}, options=args)
    except RunError as e:
        print(f"decomarl: error: {e}{final_write_error(ex.observers)}", file=sys.stderr)
        return 1
    except ConfigError as e:  # the run dir could not be started (the disk filled up since the config check)
        print(f"decomarl: error: {label}{e}", file=sys.stderr)
        return 2
    except RunInterrupted as e:
        print(f"decomarl: interrupted: {e}", file=sys.stderr)
        return 128 + e.signum
    except KeyboardInterrupt:
        print(f"decomarl: interrupted (second SIGINT): no checkpoint saved", file=sys.stderr)
        return 130
    except SacredError as e:
        print(format_sacred_error(e, short_usage), file=sys.stderr)
        return 1
    return 0 if run is not None and run.status == "COMPLETED" else 1


def _stopped_early(signum: int, frame: object) -> None:  # noqa: ARG001 - signal handler signature
    """SIGTERM before training starts (a cluster job cancelled while the run sets up): the run ends
    INTERRUPTED, with nothing to checkpoint yet, instead of dying with status RUNNING."""
    raise RunInterrupted(f"stopped by {signal.Signals(signum).name} before training started; no checkpoint", signum)


def resume_dirs(value: Any) -> list[str]:
    """``resume=<run dir>`` -> [it]; ``resume=[<dir>,<dir>,...]`` (e.g. the runs of a ``seeds=``
    list, each to go on as its own run) -> those dirs."""
    text = str(value).strip()
    dirs = [d.strip().strip("'\"") for d in text[1:-1].split(",")] if text.startswith("[") and text.endswith("]") \
        else [text]
    if not all(dirs):
        raise ConfigError(f"resume={value}: expected a run dir or a list of run dirs [<dir>,<dir>,...]")
    if len(set(map(os.path.abspath, dirs))) != len(dirs):
        raise ConfigError(f"resume={value}: a run dir is listed twice")
    return dirs


def main(argv: list[str]) -> int:
    try:
        alg, env, layers, rest, cfg = prepare(argv[1:])
        resume = cfg.get("resume") or None
        if not (cfg.get("seeds") or isinstance(resume, list)):
            root = os.path.dirname(os.path.abspath(resume)) if resume else run_root(cfg, stem(env), stem(alg))
            observers = build_observers(cfg, root, resume_dir=resume)
    except (ConfigError, RegistryError, ValueError, FileNotFoundError) as e:
        print(f"decomarl: error: {e}", file=sys.stderr)
        return 2
    except NothingToResume as e:
        print(f"decomarl: {e}", file=sys.stderr)
        return 0
    if cfg.get("seeds") or isinstance(cfg.get("resume"), list):  # each seed (or run dir) an ordinary run
        flags = argv[1:argv.index("with")] if "with" in argv else argv[1:]
        return SeedRunner(flags, seed_runs(argv, cfg), int(cfg["seeds_parallel"])).run()
    ex = make_experiment(alg, env, cfg if cfg.get("resume") else with_new_keys(layers, cfg))
    ex.observers.extend(observers)
    code = run_sacred(ex, [argv[0], *rest], normalise=lambda u: command_line_values(alg, env, u))
    for s in (signal.SIGTERM, signal.SIGINT):  # the run's record is final: a late signal cannot change its exit code
        signal.signal(s, signal.SIG_IGN)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv))
