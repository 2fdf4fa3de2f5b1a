"""Checks on a merged config that need more than the schema: registries, action types, keys that
constrain each other, the env, the checkpoint to load and the results folder. Each failure is a
one-line ``ConfigError`` raised before a run directory exists."""
from __future__ import annotations

import json
import os
import sys
import tempfile
import traceback
from typing import Any, Iterable, Mapping

from .view import FrozenConfig
from ..contracts import check_fit
from ..envs.base import EnvInfo
from ..errors import CheckpointError, ConfigError
from .key_readers import check_given_keys
from ..training.memory_preflight import check_memory
from ..modules.grouping import AgentGroups
from ..registry import agents, buffers, controllers, envs, learners, mixers, runners
from ..runners.make_env import make_env
from ..training.checkpoint import check_fits, check_meta, check_weights_finite, load_checkpoint, run_meta
from ..utils.device import resolve_device
from ..records.run_dir_lock import refuse_if_locked
from ..records.sacred_files import RESERVE_BYTES
from ..training.transfer import declared, read_source, transfer_state


def validate(cfg: Mapping[str, Any], alg_name: str = "", here: bool = True, given: Iterable[str] = (),
             files: Iterable[str] = ()) -> None:
    """Raise a one-line error for anything that would fail later in the run. ``here``: the run will
    run on this machine (a sweep checking runs for a cluster passes False: whether the GPU that
    ``device`` names exists is then checked where the run starts); ``given``: the keys the command
    line set and ``files`` the config layers (each key the user set must be read by the chosen
    components, ``key_readers``)."""
    for key, reg in (("env", envs), ("learner", learners), ("mac", controllers), ("runner", runners)):
        _known(key, cfg.get(key), reg)
    for key, reg in (("agent", agents), ("actor", agents), ("mixer", mixers)):
        if cfg.get(key):
            _known(key, cfg[key], reg)
    learner_cls = learners.get(cfg["learner"])
    check_components_fit(cfg, alg_name)
    _related_keys(cfg, here)
    check_given_keys(cfg, given, files)
    if hasattr(learner_cls, "check_config"):  # a learner's own constraints (e.g. JAD3's joint update needs a mixer)
        try:
            learner_cls.check_config(cfg)
        except ValueError as e:
            raise ConfigError(str(e)) from None
    frozen = FrozenConfig(cfg)
    info = _env_info(frozen)  # with single_agent_view: one agent that sees and does everything
    for key in ("agent_groups", "actor_groups", "critic_groups"):
        if key in cfg:
            try:
                AgentGroups(cfg[key], info.n_agents, key)
            except ValueError as e:
                raise ConfigError(str(e)) from None
    for key, reg in (("agent", agents), ("actor", agents), ("mixer", mixers)):
        component = reg.get(cfg[key]) if cfg.get(key) else None
        if hasattr(component, "check_env"):  # what a network needs from the env (e.g. entity sizes)
            try:
                component.check_env(info, frozen)
            except ValueError as e:
                raise ConfigError(str(e)) from None
    if here:  # before anything is allocated (a sweep for a cluster checks where the run starts)
        check_memory(frozen, info)
    check_results_path(str(cfg.get("local_results_path", "results")))
    if cfg.get("resume"):
        check_resume_dir(str(cfg["resume"]))
        check_checkpoint(frozen, info, str(cfg["resume"]), 0, "resume")
    elif cfg.get("checkpoint_path"):
        check_checkpoint(frozen, info, str(cfg["checkpoint_path"]), int(cfg.get("load_step", 0)), "checkpoint_path")
    elif cfg.get("transfer_from"):
        check_transfer(frozen, info, str(cfg["transfer_from"]), int(cfg.get("load_step", 0)))


def check_components_fit(cfg: Mapping[str, Any], alg_name: str = "") -> None:
    """The learner's declared needs (``contracts``) against what the env, controller, runner and
    buffer declare, before anything is built."""
    learner_cls = learners.get(cfg["learner"])
    try:
        env_type = envs.get(cfg["env"]).action_type_for(cfg.get("env_args") or {})
    except Exception as e:  # noqa: BLE001 - as _built_info: the adapter's check, or an upstream library's
        raise _build_error(cfg, e) from None
    buffer_cls = buffers.get(learner_cls.buffer)
    try:
        check_fit(cfg, env_type, learner_cls, controllers.get(cfg["mac"]), runners.get(cfg["runner"]), buffer_cls,
                  {name: runners.get(name) for name in runners.names()})
    except ValueError as e:
        raise ConfigError(f"--config={alg_name}: {e}" if alg_name else str(e)) from None


def _related_keys(cfg: Mapping[str, Any], here: bool = True) -> None:
    if cfg["buffer_size"] < cfg["batch_size"]:
        raise ConfigError(f"buffer_size: {cfg['buffer_size']} is smaller than batch_size {cfg['batch_size']}: "
                          f"the learner could never sample a batch")
    if cfg.get("extra_update_on_termination") and int(cfg.get("updates_per_round", 0)):
        raise ConfigError(f"extra_update_on_termination: True adds to the one update per new sample; "
                          f"it needs updates_per_round: 0, got {cfg['updates_per_round']}")
    if cfg.get("evaluate") and not (cfg.get("checkpoint_path") or cfg.get("transfer_from")):
        raise ConfigError("evaluate: True needs checkpoint_path or transfer_from (a run dir or checkpoint file "
                          "to evaluate)")
    if cfg.get("transfer_from") and cfg.get("checkpoint_path"):
        raise ConfigError("transfer_from: starts a run from another run's agent weights; leave checkpoint_path "
                          "unset (it loads a checkpoint of this very config)")
    check_resume_alone(cfg)
    check_seeds(cfg)
    try:
        resolve_device(cfg.get("device") or "cpu", present=here)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def check_resume_alone(cfg: Mapping[str, Any]) -> None:
    """``resume`` comes without the keys that load another checkpoint."""
    if cfg.get("resume"):
        for other in ("checkpoint_path", "evaluate", "transfer_from"):
            if cfg.get(other):
                raise ConfigError(f"resume: continues a run from its own latest checkpoint; leave {other} unset")


def check_seeds(cfg: Mapping[str, Any]) -> None:
    """``seeds``: distinct seeds (Sacred's range), not together with ``seed`` or the keys that
    continue or load one run."""
    seeds = cfg.get("seeds")
    if seeds is None:
        return
    if not isinstance(seeds, (list, tuple)) or not seeds:
        raise ConfigError(f"seeds: expected a non-empty list of seeds, e.g. seeds=[1,2,3], got {seeds!r}")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2 ** 32:
            raise ConfigError(f"seeds: {s!r} is not a seed (an int in [0, 4294967295])")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"seeds: {sorted(s for s in seeds if seeds.count(s) > 1)[0]} is listed twice")
    if "seed" in cfg:
        raise ConfigError("seeds: give either seed or seeds, not both")
    for other in ("resume", "checkpoint_path", "evaluate"):
        if cfg.get(other):
            raise ConfigError(f"seeds: trains fresh runs; {other} continues or loads one run (leave it unset)")


def check_resume_dir(path: str) -> None:
    """``resume`` names a run directory (its run.json is there)."""
    run_json = os.path.join(path, "run.json")
    if not os.path.isfile(run_json):
        raise ConfigError(f"resume={path}: not a run directory (no run.json)")
    refuse_if_locked(path, "resume")
    try:
        with open(run_json) as f:
            json.load(f)
    except (OSError, ValueError) as e:
        raise ConfigError(f"resume={path}: run.json unreadable ({e})") from None


def _built_info(cfg: FrozenConfig, test: bool) -> EnvInfo:
    """Build the training (or ``test``) env once as the run will; its EnvInfo. A failure is one
    line: the env's own ValueError, or an upstream check named with its type."""
    try:
        env = make_env(cfg, test=test)
    except Exception as e:  # noqa: BLE001 - ValueError from the adapter, or an upstream library's own check
        raise _build_error(cfg, e, test) from None
    try:
        return env.get_env_info()
    finally:
        env.close()


def _build_error(cfg: Mapping[str, Any], e: BaseException, test: bool = False) -> ConfigError:
    """The one line for an env that could not be built: the adapter's own ValueError (it names its
    key), else the upstream error with the env_args keys given to the env library."""
    first = (str(e).strip().splitlines() or [""])[0]
    if test:
        return ConfigError(f"test_env_args: the test env could not be built ({first})")
    if isinstance(e, ValueError) and _raised_here(e):
        return ConfigError(first)
    kwargs = (cfg.get("env_args") or {}).get("kwargs") or {}
    given = f"env_args.kwargs: {', '.join(f'{k}={v!r}' for k, v in kwargs.items())}" if kwargs else "env_args"
    return ConfigError(f"{given}: env '{cfg['env']}' could not be built with these env_args "
                       f"({type(e).__name__}: {first})")


def _raised_here(e: BaseException) -> bool:
    """The exception comes from this package's own code (not numpy's or an env library's)."""
    frames = traceback.extract_tb(e.__traceback__)
    return bool(frames) and os.path.abspath(frames[-1].filename).startswith(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _env_info(cfg: FrozenConfig) -> EnvInfo:
    """The env's EnvInfo (checks env_args keys and values); with ``test_env_args``, the test env
    must have the same spaces and episode limit."""
    info = _built_info(cfg, test=False)
    if cfg.get("test_env_args") and _built_info(cfg, test=True) != info:
        raise ConfigError("test_env_args: the test env differs from the training env in its agents, "
                          "observation, state or action sizes or episode limit; the policy could not run on it")
    return info


def check_results_path(path: str) -> None:
    """``local_results_path`` is a folder this process can create files in (or can create)."""
    if not path.strip():
        raise ConfigError("local_results_path: empty; give a folder (e.g. results)")
    probe = os.path.abspath(path)
    too_long = [p for p in probe.split(os.sep) if len(os.fsencode(p)) > 255]
    if too_long or len(os.fsencode(probe)) > 3800:  # PATH_MAX 4096, less the run dir's own names
        what = f"the name {too_long[0][:40]}... is {len(too_long[0])} characters (at most 255)" if too_long \
            else f"the path is {len(probe)} characters (runs need at most 3800)"
        raise ConfigError(f"local_results_path={path}: too long: {what}")
    while not os.path.exists(probe):
        if os.path.islink(probe):
            raise ConfigError(f"local_results_path={path}: {probe} is a dangling symlink (to {os.readlink(probe)})")
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if not os.path.isdir(probe):
        raise ConfigError(f"local_results_path={path}: {probe} is a file, not a directory")
    try:  # os.access is no help as root: try for real, with the bytes a run dir holds in reserve
        with tempfile.TemporaryFile(dir=probe) as f:
            f.write(os.urandom(RESERVE_BYTES))
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        raise ConfigError(f"local_results_path={path}: cannot write in {probe} ({e.strerror})") from None


def check_checkpoint(cfg: FrozenConfig, info: EnvInfo, source: str, load_step: int, key: str) -> None:
    """The checkpoint exists, is readable, was written by this method on this env, and every tensor
    fits the networks this config builds (a learner is built here to compare shapes)."""
    cfg = FrozenConfig({"seed": 0, **cfg.to_dict()})  # Sacred adds the seed later; shapes do not depend on it
    try:
        path, ckpt = load_checkpoint(source, load_step, warn=_warn)
        check_weights_finite(path, ckpt)
        check_meta(path, ckpt, run_meta(cfg, info))
        mac = controllers.get(cfg.mac)(info, cfg)
        learner = learners.get(cfg.learner)(mac, info, cfg)
        check_fits(path, ckpt["learner"], learner.state_dict())
    except FileNotFoundError as e:
        raise ConfigError(str(e).replace("checkpoint_path=", f"{key}=")) from None
    except CheckpointError as e:
        raise ConfigError(f"{key}: {e}") from None


def check_transfer(cfg: FrozenConfig, info: EnvInfo, source: str, load_step: int) -> None:
    """``transfer_from``: this learner declares weights that transfer, the checkpoint is readable,
    of this learner and env, and its agent weights fit the networks this config builds."""
    cfg = FrozenConfig({"seed": 0, **cfg.to_dict()})  # Sacred adds the seed later; shapes do not depend on it
    try:
        declared(learners.get(cfg.learner), cfg.learner)
        path, ckpt = read_source(source, load_step, warn=_warn)
        learner = learners.get(cfg.learner)(controllers.get(cfg.mac)(info, cfg), info, cfg)
        transfer_state(path, ckpt, learner, cfg, info)
    except CheckpointError as e:
        raise ConfigError(str(e)) from None


def _warn(msg: str) -> None:
    print(f"decomarl: warning: {msg}", file=sys.stderr)


def _known(key: str, name: Any, registry: Any) -> None:
    if not isinstance(name, str) or name not in registry:  # a list (e.g. mixer=[1]) is unhashable
        raise ConfigError(f"{key}: unknown {registry.kind} '{name}'; available: {', '.join(registry.names())}")
