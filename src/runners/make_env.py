"""Build the env a config names, optionally seen as one agent (the single-agent baselines)."""
from __future__ import annotations

from typing import Any

from ..envs.base import MultiAgentEnv
from ..registry import envs


def make_env(cfg: Any) -> MultiAgentEnv:
    env = envs.get(cfg.env).from_args(dict(cfg.env_args))
    if cfg.single_agent_view:
        from ..envs.single_agent_view import SingleAgentView
        env = SingleAgentView(env)
    return env
