"""Controller for discrete recurrent agents: builds inputs, keeps hidden states, picks actions."""
from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F

from ..components.action_selectors import epsilon_greedy
from ..components.episode_buffer import EpisodeBatch
from ..envs.base import EnvInfo
from ..modules.grouping import AgentGroups
from ..registry import agents, controllers
from ..utils.device import device_of
from ..utils.schedules import LinearSchedule


@controllers.register("discrete")
class DiscreteController(nn.Module):
    """All agents in one batched network; input = obs [+ one-hot last action] [+ one-hot agent id]."""

    action_type, output = "discrete", "agent_q"  # contracts.Controller
    # key_readers: the config keys it reads
    reads_keys = frozenset({"agent", "agent_groups", "hidden_dim", "obs_last_action", "obs_agent_id",
        "epsilon_start", "epsilon_finish", "epsilon_anneal_time"})

    def __init__(self, info: EnvInfo, cfg: Any) -> None:
        super().__init__()
        self.n_agents, self.n_actions = info.n_agents, info.n_actions
        self.obs_last_action, self.obs_agent_id = cfg.obs_last_action, cfg.obs_agent_id
        input_dim = info.obs_shape + self.n_actions * self.obs_last_action + self.n_agents * self.obs_agent_id
        groups = AgentGroups(cfg.agent_groups, info.n_agents, "agent_groups")
        agent_cls = agents.get(cfg.agent)
        if hasattr(agent_cls, "from_config"):  # an agent with its own keys (the transformer)
            self.agent = agent_cls.from_config(input_dim, self.n_actions, groups, info, cfg)
        else:
            self.agent = agent_cls(input_dim, self.n_actions, groups, hidden_dim=cfg.hidden_dim)
        self.epsilon = LinearSchedule(cfg.epsilon_start, cfg.epsilon_finish, cfg.epsilon_anneal_time)
        self.generator = torch.Generator().manual_seed(int(cfg.seed))
        self.hidden: torch.Tensor | None = None
        self.last_actions: torch.Tensor | None = None
        self.device = device_of(cfg)
        self.to(self.device)  # built on the CPU first: the same initial weights on every device

    def build_inputs(self, obs: torch.Tensor, last_actions: torch.Tensor | None) -> torch.Tensor:
        """``obs (..., N, O)``, ``last_actions (..., N)`` long (or None at t=0) -> ``(..., N, in)``."""
        parts = [obs]
        if self.obs_last_action:
            if last_actions is None:
                parts.append(obs.new_zeros(*obs.shape[:-1], self.n_actions))
            else:
                parts.append(F.one_hot(last_actions, self.n_actions).to(obs.dtype))
        if self.obs_agent_id:
            eye = torch.eye(self.n_agents, dtype=obs.dtype, device=obs.device)
            parts.append(eye.expand(*obs.shape[:-2], self.n_agents, self.n_agents))
        return torch.cat(parts, dim=-1)

    def init_hidden(self, batch_size: int) -> None:
        self.hidden = self.agent.init_hidden(batch_size)
        self.last_actions = None

    @torch.no_grad()
    def select_actions(self, obs: torch.Tensor, avail: torch.Tensor, t_env: int, test_mode: bool) -> torch.Tensor:
        """One environment step for ``B`` envs: ``obs (B, N, O)`` -> actions ``(B, N)`` (on the run's device)."""
        obs, avail = obs.to(self.device), avail.to(self.device)
        q, self.hidden = self.agent(self.build_inputs(obs, self.last_actions), self.hidden)
        eps = 0.0 if test_mode else self.epsilon(t_env)
        actions = epsilon_greedy(q, avail, eps, self.generator)
        self.last_actions = actions
        return actions

    def exploration(self, t_env: int) -> dict[str, float]:
        return {"epsilon": self.epsilon(t_env)}

    def q_sequence(self, batch: EpisodeBatch, hidden: bool = False,
                   start: int = 0) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Q-values for every step 0..T of whole episodes: ``(B, T+1, N, A)``; with ``hidden`` also
        the agents' hidden states after each step, ``(B, T+1, N, H)`` (agents that offer them).
        ``start`` > 0: the recurrence begins at step ``start`` from the initial hidden state (the
        last action it sees is still the real one); the rows of earlier steps are zeros.
        Only the steps an episode has are computed (its observations 0..L for L steps, where the
        batch knows its lengths); the others are zeros."""
        B = batch.obs.shape[0]
        prev = None
        if self.obs_last_action:
            prev = torch.cat([torch.zeros_like(batch.actions[:, :1]), batch.actions], dim=1)
        inputs = self.build_inputs(batch.obs, prev)
        if self.obs_last_action:  # no previous action at t = 0
            inputs[:, 0, :, batch.obs.shape[-1]:batch.obs.shape[-1] + self.n_actions] = 0
        args = (inputs[:, start:], self.agent.init_hidden(B), batch.live_steps(extra=1 - start))
        out = self.agent.forward_sequence(*args, return_hidden=True) if hidden else self.agent.forward_sequence(*args)
        if start == 0:
            return out

        def pad(x: torch.Tensor) -> torch.Tensor:
            return torch.cat([x.new_zeros(B, start, *x.shape[2:]), x], dim=1)
        return tuple(pad(x) for x in out) if hidden else pad(out)
