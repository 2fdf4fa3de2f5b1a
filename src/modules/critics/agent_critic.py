"""Per-agent critic Q_a(o_a, u_a): a three-layer MLP with grouped weights, for FACMAC/JAD3/IQL."""
from __future__ import annotations

import torch
import torch.nn as nn

from ...registry import critics
from ..grouped import GroupedLinear, grouped_mlp
from ..grouping import AgentGroups


@critics.register("agent")
class AgentCritic(nn.Module):
    """``copies`` independent approximations of every Q_a, all computed in one batched forward.

    ``forward(obs (..., N, O), actions (..., N, A))`` -> ``(..., copies, N)``; ``copies=c``
    computes the first c approximations alone, ``(..., c, N)``.
    """

    def __init__(self, obs_dim: int, action_dim: int, groups: AgentGroups, hidden_dim: int = 64,
                 copies: int = 1) -> None:
        super().__init__()
        self.copies, self.n_agents = copies, groups.index.numel()
        virtual = groups.repeated(copies)
        self.fc1 = GroupedLinear(obs_dim + action_dim, hidden_dim, virtual)
        self.fc2 = GroupedLinear(hidden_dim, hidden_dim, virtual)
        self.fc3 = GroupedLinear(hidden_dim, 1, virtual)

    def forward(self, obs: torch.Tensor, actions: torch.Tensor, copies: int | None = None) -> torch.Tensor:
        copies = self.copies if copies is None else copies
        x = torch.cat([obs, actions], dim=-1)
        if copies > 1:  # (..., copies·N, in), copy-major; expand + reshape is one copy (repeat is slower)
            x = x.unsqueeze(-3).expand(*x.shape[:-2], copies, *x.shape[-2:]).reshape(
                *x.shape[:-2], copies * x.shape[-2], x.shape[-1])
        q = grouped_mlp([self.fc1, self.fc2, self.fc3], x)
        return q.reshape(*obs.shape[:-2], copies, self.n_agents)
