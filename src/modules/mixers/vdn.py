"""VDN: Q_tot = sum_a Q_a."""
from __future__ import annotations

import torch
import torch.nn as nn

from ...registry import mixers


@mixers.register("vdn")
class VDNMixer(nn.Module):
    """With one copy ``(..., N)`` -> ``(..., 1)``; with K copies ``(..., K, N)`` -> ``(..., K)``."""

    each_step_alone = True  # Q_tot of a step reads that step only: any rows of steps can be mixed

    def __init__(self, n_agents: int, state_dim: int, copies: int = 1, **_: object) -> None:
        super().__init__()
        self.copies = copies

    def forward(self, agent_qs: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        return agent_qs.sum(dim=-1, keepdim=self.copies == 1)
