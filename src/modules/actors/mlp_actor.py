"""Deterministic MLP actor: three layers, tanh output scaled to the action Box."""
from __future__ import annotations

from typing import Sequence

import torch
import torch.nn as nn

from ...registry import agents
from ..grouped import GroupedLinear, grouped_mlp
from ..grouping import AgentGroups


@agents.register("mlp_actor")
class MLPActor(nn.Module):
    """``π_a(o_a)`` for every agent in one batched forward: ``(..., N, in)`` -> ``(..., N, A)``.

    An actor for the continuous controller provides ``preactivation`` and ``squash`` with
    ``forward = squash ∘ preactivation`` (the learners log saturation and may penalise ``z``).
    """

    def __init__(self, input_dim: int, n_actions: int, groups: AgentGroups, hidden_dim: int = 64,
                 low: Sequence[float] = (-1.0,), high: Sequence[float] = (1.0,)) -> None:
        super().__init__()
        self.fc1 = GroupedLinear(input_dim, hidden_dim, groups)
        self.fc2 = GroupedLinear(hidden_dim, hidden_dim, groups)
        self.fc3 = GroupedLinear(hidden_dim, n_actions, groups)
        low_t = torch.as_tensor(low, dtype=torch.float32).expand(n_actions)
        high_t = torch.as_tensor(high, dtype=torch.float32).expand(n_actions)
        self.register_buffer("scale", (high_t - low_t) / 2, persistent=False)
        self.register_buffer("centre", (high_t + low_t) / 2, persistent=False)

    def preactivation(self, inputs: torch.Tensor) -> torch.Tensor:
        """``z``, the last layer's output before the tanh."""
        return grouped_mlp([self.fc1, self.fc2, self.fc3], inputs)

    def squash(self, z: torch.Tensor) -> torch.Tensor:
        """``z`` -> the action Box: ``centre + scale · tanh(z)``."""
        return self.centre + self.scale * torch.tanh(z)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self.squash(self.preactivation(inputs))
