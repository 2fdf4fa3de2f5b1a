"""Shared pieces of every learner: TD targets, masked losses and target-network updates."""
from __future__ import annotations

from typing import Iterable

import torch
import torch.nn as nn


def td_target(reward: torch.Tensor, terminated: torch.Tensor, next_value: torch.Tensor, gamma: float) -> torch.Tensor:
    """y = r + γ (1 − terminated) · V(s'): a time-limit cut (truncated) still bootstraps."""
    return reward + gamma * (1.0 - terminated) * next_value


def td_lambda_target(reward: torch.Tensor, terminated: torch.Tensor, filled: torch.Tensor,
                     next_value: torch.Tensor, gamma: float, td_lambda: float) -> torch.Tensor:
    """TD(λ) returns of whole episodes, computed backwards over time (dim 1):

        G_t = r_t + γ (1 − terminated_t) [(1 − λ) V_{t+1} + λ G_{t+1}],

    with ``next_value[:, t] = V_{t+1}`` (B, T[, ...]) and G_{t+1} replaced by V_{t+1} after the
    episode's last filled step, so a time-limit cut bootstraps fully and padding never leaks in.
    λ = 0 is the one-step ``td_target``; λ = 1 the discounted return bootstrapped at the cut."""
    shape = (*reward.shape, *(1,) * (next_value.dim() - reward.dim()))
    r, term, filled = reward.view(shape), terminated.view(shape), filled.view(shape)
    out, T = torch.empty_like(next_value), reward.shape[1]
    for t in reversed(range(T)):  # G_{t+1} where step t+1 is real, else V_{t+1}
        g_next = next_value[:, t] if t + 1 == T else torch.where(filled[:, t + 1] > 0, out[:, t + 1], next_value[:, t])
        out[:, t] = r[:, t] + gamma * (1.0 - term[:, t]) * ((1.0 - td_lambda) * next_value[:, t] + td_lambda * g_next)
    return out


def masked_mse(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean squared error over the entries where ``mask`` is 1."""
    err = (pred - target) * mask
    return err.pow(2).sum() / mask.sum().clamp(min=1.0)


@torch.no_grad()
def soft_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """target ← (1 − τ)·target + τ·online, fused over all parameters."""
    t_params = list(target.parameters())
    if t_params:  # a parameter-free module (the VDN mixer) has nothing to update; _foreach_ rejects []
        torch._foreach_lerp_(t_params, list(online.parameters()), tau)


@torch.no_grad()
def hard_update(target: nn.Module, online: nn.Module) -> None:
    target.load_state_dict(online.state_dict())


class TargetUpdater:
    """Hard copies every ``interval`` updates (``mode: hard``) or polyak τ each update (``soft``)."""

    def __init__(self, mode: str, interval: int, tau: float) -> None:
        if mode not in ("hard", "soft"):
            raise ValueError(f"target_update_mode: must be 'hard' or 'soft', got {mode!r}")
        self.mode, self.interval, self.tau = mode, interval, tau

    def __call__(self, n_updates: int, pairs: Iterable[tuple[nn.Module, nn.Module]]) -> None:
        for target, online in pairs:
            if self.mode == "soft":
                soft_update(target, online, self.tau)
            elif n_updates % self.interval == 0:
                hard_update(target, online)


def adam(params: list[torch.Tensor], lr: float, eps: float = 1e-8, fused: bool = False) -> torch.optim.Adam:
    """Adam (ε = ``eps``) with the multi-tensor (foreach) kernels: on CPU, PyTorch's default is a
    Python loop over parameters, which small networks pay for in per-op overhead. ``fused``: one
    kernel for the whole step (on one flat tensor: 42 µs against 99 µs for foreach, 20k parameters)."""
    kernel = {"fused": True} if fused else {"foreach": True}
    return torch.optim.Adam(params, lr=lr, eps=float(eps), **kernel)


def grad_step(optimiser: torch.optim.Optimizer, params: list[torch.Tensor], loss: torch.Tensor, clip: float) -> float:
    """Backward, clip the gradient norm, step; returns the pre-clip norm. (The actor-critic
    learners step through ``FlatParameters.grad_step`` instead.)"""
    optimiser.zero_grad(set_to_none=True)
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(params, clip, foreach=True)
    optimiser.step()
    return float(norm)
