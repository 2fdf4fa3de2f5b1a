"""Gumbel-softmax (Jang et al. 2017; Maddison et al. 2017), the trick discrete MADDPG uses to pass
a sampled one-hot action to the critic and still get a gradient into the actor's logits."""
from __future__ import annotations

import torch
import torch.nn.functional as F

from ..utils.device import draw

UNAVAILABLE = -1e10  # logit of an unavailable action: never sampled, finite (no NaN in softmax)


def sample_gumbel(shape: torch.Size | tuple[int, ...], generator: torch.Generator | None = None,
                  dtype: torch.dtype = torch.float32, device: torch.device | str = "cpu") -> torch.Tensor:
    """Standard Gumbel noise g = −log(−log U), U ~ U(0, 1), drawn from ``generator``, on ``device``."""
    u = draw(torch.rand, shape, generator=generator, device=torch.device(device), dtype=dtype)
    tiny = torch.finfo(dtype).tiny
    return -torch.log((-torch.log(u.clamp(min=tiny))).clamp(min=tiny))


def mask_unavailable(logits: torch.Tensor, avail: torch.Tensor | None) -> torch.Tensor:
    """Logits with unavailable actions (``avail == 0``) set to a large negative value."""
    return logits if avail is None else logits.masked_fill(avail == 0, UNAVAILABLE)


def gumbel_softmax_st(logits: torch.Tensor, temperature: float, noise: torch.Tensor) -> torch.Tensor:
    """Straight-through hard Gumbel-softmax over the last axis, with the Gumbel ``noise`` given.

    y_soft = softmax((logits + g) / τ);  forward: one_hot(argmax y_soft);  backward: ∂y_soft.
    The forward value is exactly one-hot (``y_hard + (y_soft − y_soft.detach())`` is y_hard up to
    the rounding of y_soft − y_soft, which is exactly 0)."""
    y_soft = F.softmax((logits + noise) / temperature, dim=-1)
    y_hard = F.one_hot(y_soft.argmax(-1), logits.shape[-1]).to(y_soft.dtype)
    return y_hard + (y_soft - y_soft.detach())


def gumbel_softmax(logits: torch.Tensor, temperature: float = 1.0, generator: torch.Generator | None = None,
                   avail: torch.Tensor | None = None) -> torch.Tensor:
    """``gumbel_softmax_st`` with fresh noise from ``generator`` and unavailable actions masked."""
    logits = mask_unavailable(logits, avail)
    return gumbel_softmax_st(logits, temperature, sample_gumbel(logits.shape, generator, logits.dtype, logits.device))
