"""MADDPG's centralised critic Q(s, u_1..u_N): one MLP on the state and every agent's action."""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from ...registry import critics


@critics.register("central")
class CentralCritic(nn.Module):
    """``forward(state (..., S), joint_actions (..., N·A))`` -> ``(..., 1)``."""

    def __init__(self, state_dim: int, joint_action_dim: int, hidden_dim: int = 64) -> None:
        super().__init__()
        self.fc1 = nn.Linear(state_dim + joint_action_dim, hidden_dim)
        self.fc2 = nn.Linear(hidden_dim, hidden_dim)
        self.fc3 = nn.Linear(hidden_dim, 1)

    def forward(self, state: torch.Tensor, joint_actions: torch.Tensor) -> torch.Tensor:
        x = torch.cat([state, joint_actions], dim=-1)
        return self.fc3(F.relu(self.fc2(F.relu(self.fc1(x)))))
