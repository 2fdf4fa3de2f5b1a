"""VDN: Q_tot = sum_a Q_a."""
from __future__ import annotations

import torch
import torch.nn as nn

from ...registry import mixers


@mixers.register("vdn")
class VDNMixer(nn.Module):
    def __init__(self, n_agents: int, state_dim: int, **_: object) -> None:
        super().__init__()

    def forward(self, agent_qs: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        """``agent_qs (..., N)`` -> ``(..., 1)``."""
        return agent_qs.sum(dim=-1, keepdim=True)
