"""The DRQN agent of QMIX/VDN/IQL: Linear -> ReLU -> GRU -> Linear, grouped weights."""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from ...components.live_steps import LiveSteps
from ...registry import agents
from ..grouped import GroupedGRUCell, GroupedLinear
from ..grouping import AgentGroups


@agents.register("rnn")
class RNNAgent(nn.Module):
    """Q-values for every agent at once; inputs ``(..., n_agents, input_dim)``."""

    def __init__(self, input_dim: int, n_actions: int, groups: AgentGroups, hidden_dim: int = 64) -> None:
        super().__init__()
        self.hidden_dim = hidden_dim
        self.n_agents = groups.index.numel()
        self.fc1 = GroupedLinear(input_dim, hidden_dim, groups)
        self.rnn = GroupedGRUCell(hidden_dim, hidden_dim, groups)
        self.fc2 = GroupedLinear(hidden_dim, n_actions, groups)

    def init_hidden(self, batch_size: int) -> torch.Tensor:
        return self.fc1.weight.new_zeros(batch_size, self.n_agents, self.hidden_dim)

    def forward(self, inputs: torch.Tensor, hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step: ``inputs (B, N, in)``, ``hidden (B, N, H)`` -> ``q (B, N, A)``, new hidden."""
        h = self.rnn(F.relu(self.fc1(inputs)), hidden)
        return self.fc2(h), h

    def forward_sequence(self, inputs: torch.Tensor, hidden: torch.Tensor,
                         live: LiveSteps | None = None) -> torch.Tensor:
        """Whole episodes from their start: ``inputs (B, T, N, in)`` -> ``q (B, T, N, A)``; with
        ``live`` only the steps each episode has (zeros elsewhere)."""
        if live is None:
            return self.fc2(self.rnn.sequence(F.relu(self.fc1(inputs)), hidden))
        hs = self.rnn.packed_sequence(F.relu(self.fc1(live.pack(inputs))), hidden, live)
        return live.unpack(self.fc2(hs))
