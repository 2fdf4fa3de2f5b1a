"""ε-greedy choice among available discrete actions."""
from __future__ import annotations

import torch


def epsilon_greedy(q: torch.Tensor, avail: torch.Tensor, epsilon: float,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """``q, avail (..., A)`` -> actions ``(...)``: random available action with prob. ε, else greedy."""
    masked = q.masked_fill(avail == 0, float("-inf"))
    greedy = masked.argmax(dim=-1)
    if epsilon <= 0:
        return greedy
    random = torch.multinomial(avail.reshape(-1, avail.shape[-1]).float(), 1, generator=generator).view(greedy.shape)
    pick_random = torch.rand(greedy.shape, generator=generator) < epsilon
    return torch.where(pick_random, random, greedy)
