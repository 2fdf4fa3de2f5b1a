"""Controller for deterministic continuous actors with Gaussian exploration.

Training actions: uniform in the Box for the first ``start_steps`` env steps, then
π(o) + N(0, σ_t) with σ_t decayed linearly from ``sigma_start`` to ``sigma_finish`` over
``sigma_anneal_time`` steps (where the decay starts and ends: ``sigma_schedule``), clipped to the Box. Test actions are π(o).
"""
from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn

from ..components.obs_history import feature_dim
from ..envs.base import EnvInfo
from ..modules.grouping import AgentGroups
from ..registry import agents, controllers
from ..utils.device import device_of, draw
from ..utils.schedules import sigma_schedule


def add_agent_id(x: torch.Tensor, n_agents: int) -> torch.Tensor:
    """Append a one-hot agent id to ``(..., N, F)`` inputs."""
    eye = torch.eye(n_agents, dtype=x.dtype, device=x.device).expand(*x.shape[:-2], n_agents, n_agents)
    return torch.cat([x, eye], dim=-1)


@controllers.register("continuous")
class ContinuousController(nn.Module):
    """Deterministic actors (``actor_groups`` sharing) with Gaussian exploration, actions in the env's bounds."""

    action_type, output = "continuous", "actions"  # contracts.Controller
    # key_readers: the config keys it reads
    reads_keys = frozenset({"actor", "actor_groups", "actor_hidden_dim", "obs_agent_id", "obs_history",
        "sigma_start", "sigma_finish", "sigma_anneal_time", "sigma_schedule", "start_steps"})

    def __init__(self, info: EnvInfo, cfg: Any) -> None:
        super().__init__()
        self.n_agents, self.action_dim = info.n_agents, info.n_actions
        self.obs_agent_id = bool(cfg.obs_agent_id)
        self.input_dim = feature_dim(info.obs_shape, info.n_actions, int(cfg.obs_history))  # what the runner gives
        groups = AgentGroups(cfg.actor_groups, info.n_agents, "actor_groups")
        self.actor = agents.get(cfg.actor)(self.input_dim + self.n_agents * self.obs_agent_id, self.action_dim,
                                           groups, hidden_dim=cfg.actor_hidden_dim,
                                           low=info.action_low, high=info.action_high)
        for method in ("preactivation", "squash"):  # the learners read the pre-tanh output
            if not callable(getattr(self.actor, method, None)):
                raise ValueError(f"actor: '{cfg.actor}' must define {method}() for the continuous controller "
                                 f"(forward = squash(preactivation(inputs)))")
        self.register_buffer("low", torch.tensor(info.action_low, dtype=torch.float32), persistent=False)
        self.register_buffer("high", torch.tensor(info.action_high, dtype=torch.float32), persistent=False)
        self.sigma = sigma_schedule(cfg.sigma_start, cfg.sigma_finish, cfg)
        self.start_steps = int(cfg.start_steps)
        self.generator = torch.Generator().manual_seed(int(cfg.seed))
        self.device = device_of(cfg)
        self.to(self.device)  # built on the CPU first: the same initial weights on every device

    def _inputs(self, obs: torch.Tensor) -> torch.Tensor:
        return add_agent_id(obs, self.n_agents) if self.obs_agent_id else obs

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Deterministic actions π(o) for ``obs (..., N, F)`` -> ``(..., N, A)``."""
        return self.actor(self._inputs(obs))

    def policy(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(π(o), z)``: the actions and the actor's output before the tanh, ``π(o) = squash(z)``."""
        z = self.actor.preactivation(self._inputs(obs))
        return self.actor.squash(z), z

    def init_hidden(self, batch_size: int) -> None:  # feed-forward: nothing to reset
        pass

    def clip(self, actions: torch.Tensor) -> torch.Tensor:
        return torch.max(torch.min(actions, self.high), self.low)

    @torch.no_grad()
    def select_actions(self, obs: torch.Tensor, avail: torch.Tensor | None, t_env: int, test_mode: bool) -> torch.Tensor:
        """``obs (B, N, F)`` -> actions ``(B, N, A)`` in the Box (on the run's device)."""
        obs = obs.to(self.device)
        if test_mode:
            return self(obs)
        shape = (*obs.shape[:-1], self.action_dim)
        if t_env < self.start_steps:
            u = draw(torch.rand, shape, generator=self.generator, device=self.device)
            return self.low + u * (self.high - self.low)
        noise = draw(torch.randn, shape, generator=self.generator, device=self.device) * self.sigma(t_env)
        return self.clip(self(obs) + noise)

    def exploration(self, t_env: int) -> dict[str, float]:
        return {"sigma": self.sigma(t_env)}
