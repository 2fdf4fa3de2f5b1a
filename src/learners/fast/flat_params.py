"""Parameters of several modules kept in one contiguous buffer, their gradients in another.

Small networks on CPU pay ~8 µs per torch op, so an Adam step, a gradient-norm clip and a
Polyak update over ~20 tensors cost more than the arithmetic. With the parameters laid out
in one buffer each of these is a single op on ``flat``. The modules keep their own
``nn.Parameter`` leaves: autograd, ``state_dict`` and ``load_state_dict`` see no change; only
the storage moves.

Gradients accumulate in place into ``flat.grad`` through per-leaf views. So clear them with
``zero_grad`` here, never with ``set_to_none`` (``module.zero_grad()``, ``optimizer.zero_grad()``),
which would cut a leaf's gradient off the buffer.
"""
from __future__ import annotations

from typing import Iterable

import torch
import torch.nn as nn


class FlatParameters:
    """``flat``: every parameter of ``modules`` (``None`` entries skipped) in one 1-D
    ``nn.Parameter``; ``leaves``: the modules' own parameters, now views into it."""

    def __init__(self, modules: Iterable[nn.Module | None], grads: bool = True) -> None:
        self.leaves = [p for m in modules if m is not None for p in m.parameters()]
        with torch.no_grad():
            data = torch.cat([p.reshape(-1) for p in self.leaves]) if self.leaves else torch.zeros(0, device="cpu")
        self.flat = nn.Parameter(data)
        if grads:
            self.flat.grad = torch.zeros_like(data)
        offset = 0
        for p in self.leaves:
            n = p.numel()
            p.data = self.flat.data[offset:offset + n].view_as(p)
            if grads:
                p.grad = self.flat.grad[offset:offset + n].view_as(p)
            offset += n

    def zero_grad(self) -> None:
        self.flat.grad.zero_()

    def grads_linked(self) -> bool:
        """Whether every leaf's gradient is still a view into ``flat.grad``."""
        base = self.flat.grad.untyped_storage().data_ptr()
        return all(p.grad is not None and p.grad.untyped_storage().data_ptr() == base for p in self.leaves)

    def grad_step(self, optimiser: torch.optim.Optimizer, loss: torch.Tensor, clip: float,
                  only_these: bool = False, parts: torch.Tensor | None = None) -> float:
        """Backward, clip the gradient norm, step ``optimiser`` (built on ``[flat]``); returns the
        pre-clip norm. ``only_these``: gradients flow into these leaves alone (an actor step
        through a critic leaves the critic's gradients untouched). ``parts`` (``copy_index``):
        clip each part's gradient norm on its own."""
        self.zero_grad()
        loss.backward(inputs=self.leaves if only_these else None)
        norm = self.clip_grad_norm_(clip) if parts is None else self.clip_grad_norm_per_part_(clip, parts)
        optimiser.step()
        return float(norm)

    def copy_index(self, copies: int) -> torch.Tensor:
        """For every entry of ``flat``, which of ``copies`` stacked approximations it belongs to:
        each leaf's leading axis holds the copies one after another (copy-major, as the grouped
        layers lay them out). A leaf without such an axis is a one-line error."""
        parts = [torch.zeros(0, dtype=torch.long, device=self.flat.device)]
        for p in self.leaves:
            lead = p.shape[0] if p.dim() else 0
            if lead == 0 or lead % copies:
                raise ValueError(f"a parameter of shape {tuple(p.shape)} has no leading axis of {copies} copies: "
                                 f"the gradient cannot be clipped per approximation")
            rows = torch.arange(lead, device=p.device) // (lead // copies)
            parts.append(rows.view(-1, *([1] * (p.dim() - 1))).expand_as(p).reshape(-1))
        return torch.cat(parts)

    @torch.no_grad()
    def clip_grad_norm_per_part_(self, max_norm: float, parts: torch.Tensor) -> torch.Tensor:
        """g_j ← g_j·min(1, max_norm / (‖g_j‖ + 1e-6)) for every part j of ``parts``; returns the
        norm of the whole gradient before clipping."""
        g = self.flat.grad
        n = int(parts.max()) + 1
        norms = torch.zeros(n, dtype=g.dtype, device=g.device).index_add_(0, parts, g * g).sqrt_()
        g.mul_((max_norm / (norms + 1e-6)).clamp_(max=1.0)[parts])
        return norms.pow(2).sum().sqrt()

    @torch.no_grad()
    def clip_grad_norm_(self, max_norm: float) -> torch.Tensor:
        """``torch.nn.utils.clip_grad_norm_`` on the one flat gradient: g ← g·min(1, max_norm /
        (‖g‖ + 1e-6)); returns ‖g‖ before clipping."""
        norm = torch.linalg.vector_norm(self.flat.grad)
        self.flat.grad.mul_((max_norm / (norm + 1e-6)).clamp_(max=1.0))
        return norm

    @torch.no_grad()
    def lerp_towards(self, online: "FlatParameters", tau: float) -> None:
        """Polyak: self ← (1 − τ)·self + τ·online, one op for all parameters."""
        self.flat.lerp_(online.flat, tau)

    def optimiser_state(self, saved: dict) -> dict:
        """A saved optimiser state in this one-tensor layout. A state saved per parameter tensor
        (checkpoints written before flat parameters) has its per-tensor entries concatenated
        in parameter order; a state already flat is returned as it is."""
        params = saved["param_groups"][0]["params"]
        if len(saved["param_groups"]) != 1 or len(params) == 1:
            return saved
        if len(params) != len(self.leaves):
            raise ValueError(f"optimiser state: saved for {len(params)} parameter tensors, this network has "
                             f"{len(self.leaves)}")
        group = {**saved["param_groups"][0], "params": [0]}
        if not saved["state"]:  # saved before the first step
            return {"state": {}, "param_groups": [group]}
        per_tensor = [saved["state"][i] for i in params]
        state = {}
        for key, first in per_tensor[0].items():
            if first.dim() == 0:  # Adam's step count: the same for every tensor
                state[key] = first
            else:
                state[key] = torch.cat([s[key].reshape(-1) for s in per_tensor])
        return {"state": {0: state}, "param_groups": [group]}
