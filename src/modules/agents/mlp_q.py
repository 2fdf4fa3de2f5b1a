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

    def features(self, inputs: torch.Tensor) -> torch.Tensor:
        """The last hidden layer: ``(..., in) -> (..., hidden)``."""
        return F.relu(self.fc2(F.relu(self.fc1(inputs))))

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self.fc3(self.features(inputs))

    def q_of(self, inputs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Q(x, u) of one action per row, ``actions (...)`` long -> ``(...)``: only those actions'
        output weights are read (a joint-action head has n_actions ** n_agents of them), so it
        costs a fraction of ``forward(x).gather(u)``, which it equals up to float rounding."""
        return (self.features(inputs) * self.fc3.weight[actions]).sum(-1) + self.fc3.bias[actions]


def mlp_q_floats(input_dim: int, n_actions: int, hidden_dim: int) -> int:
    """The network's parameter count."""
    return (input_dim + 1) * hidden_dim + (hidden_dim + 1) * hidden_dim + (hidden_dim + 1) * n_actions
