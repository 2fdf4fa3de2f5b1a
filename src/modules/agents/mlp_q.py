"""DQN's Q network: a feed-forward MLP from the input to one Q value per (joint) action."""
from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F

from ...registry import agents


@agents.register("mlp_q")
class MLPQ(nn.Module):
    """Linear -> ReLU -> Linear -> ReLU -> Linear (the thesis's DQN agent); ``(..., in) -> (..., A)``."""

    def __init__(self, input_dim: int, n_actions: int, groups: Any = None, hidden_dim: int = 256) -> None:
        super().__init__()  # ``groups``: the agents registry's signature; one agent, nothing to group
        self.fc1 = nn.Linear(input_dim, hidden_dim)
        self.fc2 = nn.Linear(hidden_dim, hidden_dim)
        self.fc3 = nn.Linear(hidden_dim, n_actions)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self.fc3(F.relu(self.fc2(F.relu(self.fc1(inputs)))))


def mlp_q_floats(input_dim: int, n_actions: int, hidden_dim: int) -> int:
    """The network's parameter count."""
    return (input_dim + 1) * hidden_dim + (hidden_dim + 1) * hidden_dim + (hidden_dim + 1) * n_actions
