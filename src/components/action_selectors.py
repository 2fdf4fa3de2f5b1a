"""ε-greedy choice among available discrete actions."""
from __future__ import annotations

import torch

from ..utils.device import draw


def epsilon_greedy(q: torch.Tensor, avail: torch.Tensor, epsilon: float,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """``q, avail (..., A)`` -> actions ``(...)``: random available action with prob. ε, else greedy."""
    masked = q.masked_fill(avail == 0, float("-inf"))
    greedy = masked.argmax(dim=-1)
    if epsilon <= 0:
        return greedy
    home = generator.device if generator is not None else q.device  # the draws: on the generator's device
    weights = avail.reshape(-1, avail.shape[-1]).float().to(home)
    random = torch.multinomial(weights, 1, generator=generator).view(greedy.shape).to(q.device)
    pick_random = draw(torch.rand, greedy.shape, generator=generator, device=q.device) < epsilon
    return torch.where(pick_random, random, greedy)
