"""Build the env a config names, optionally seen as one agent (the single-agent baselines)."""
from __future__ import annotations

from typing import Any

from ..envs.base import MultiAgentEnv
from ..registry import envs


def make_env(cfg: Any, test: bool = False) -> MultiAgentEnv:
    """The env of ``cfg.env`` built with ``cfg.env_args``; ``test``: with ``cfg.test_env_args``
    over them (e.g. an evaluation without the Ant's rotation)."""
    args = {**dict(cfg.env_args), **(dict(cfg.get("test_env_args") or {}) if test else {})}
    env = envs.get(cfg.env).from_args(args)
    if cfg.single_agent_view:
        from ..envs.single_agent_view import SingleAgentView
        env = SingleAgentView(env)
    return env
