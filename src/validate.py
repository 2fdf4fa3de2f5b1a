"""Checks on a merged config that need the registries: component names and action types."""
from __future__ import annotations

from typing import Any, Mapping

from .config_loader import ConfigError
from .modules.grouping import AgentGroups
from .registry import agents, controllers, envs, learners, mixers, runners
from .utils.checkpoint import find_checkpoint


def validate(cfg: Mapping[str, Any], alg_name: str = "") -> None:
    """Raise a one-line error for anything that would fail later in the run."""
    for key, reg in (("env", envs), ("learner", learners), ("mac", controllers), ("runner", runners)):
        _known(key, cfg.get(key), reg)
    for key, reg in (("agent", agents), ("mixer", mixers)):
        if cfg.get(key):
            _known(key, cfg[key], reg)
    env_cls, learner_cls = envs.get(cfg["env"]), learners.get(cfg["learner"])
    env_type = env_cls.action_type_for(cfg.get("env_args") or {})
    needs = getattr(learner_cls, "action_type", None)
    if needs and needs != env_type:
        raise ConfigError(f"--config={alg_name}: learner '{cfg['learner']}' needs {needs} actions, but env "
                          f"'{cfg['env']}' with these env_args has {env_type} actions")
    for key in ("t_max", "test_nepisode", "batch_size", "buffer_size", "batch_size_run"):
        if key in cfg and (not isinstance(cfg[key], int) or cfg[key] <= 0):
            raise ConfigError(f"{key}: must be a positive integer, got {cfg[key]!r}")
    for key in ("actor_preact_reg", "target_tau"):
        if key in cfg and (isinstance(cfg[key], bool) or not isinstance(cfg[key], (int, float)) or cfg[key] < 0):
            raise ConfigError(f"{key}: must be a number >= 0, got {cfg[key]!r}")
    if cfg.get("target_update_mode") not in (None, "hard", "soft"):
        raise ConfigError(f"target_update_mode: must be 'hard' or 'soft', got {cfg['target_update_mode']!r}")
    if cfg.get("checkpoint_path"):
        try:
            find_checkpoint(cfg["checkpoint_path"], int(cfg.get("load_step", 0)))
        except FileNotFoundError as e:
            raise ConfigError(str(e)) from None
    env = env_cls.from_args(dict(cfg.get("env_args") or {}))  # checks env_args keys and values
    n_agents = env.get_env_info().n_agents
    env.close()
    for key in ("agent_groups", "actor_groups", "critic_groups"):
        if key in cfg:
            try:
                AgentGroups(cfg[key], n_agents, key)
            except ValueError as e:
                raise ConfigError(str(e)) from None


def _known(key: str, name: Any, registry: Any) -> None:
    if not isinstance(name, str) or name not in registry:  # a list (e.g. mixer=[1]) is unhashable
        raise ConfigError(f"{key}: unknown {registry.kind} '{name}'; available: {', '.join(registry.names())}")
