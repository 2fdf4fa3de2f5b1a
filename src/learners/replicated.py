"""The losses of several replicas of one learner (one per seed) as one computation.

``joint_call`` evaluates a learner's loss for every replica with ``torch.func.vmap`` over the
replicas' stacked parameters (``functional_call`` puts replica k's parameters into the shared
modules for slice k): one batched forward, and, through ``joint_backward``, one backward that
leaves each replica's gradient in its own ``FlatParameters``. Each replica then clips and steps
its own optimiser, so replicas share no state. With one replica the loss is called as it is,
so a single run computes exactly what it always did.

A loss given to ``joint_call`` must be a pure function of tensors and the learner's modules (no
random draws, no ``.item()``, no in-place change of a module's state): the ``critic_loss`` and
``policy_loss`` of the actor-critic learners are. Several replicas run the eager loss (the class's
method) even with ``compile: true``: ``torch.compile`` does not trace inside ``vmap``.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

import torch
import torch.nn as nn

from .flat_params import FlatParameters


class _LossModule(nn.Module):
    """The modules a loss reads, as one module whose forward is the loss (for ``functional_call``)."""

    def __init__(self, modules: dict[str, nn.Module], loss: Callable[..., Any]) -> None:
        super().__init__()
        self.parts = nn.ModuleDict(modules)
        self.loss = loss

    def forward(self, *args: Any) -> Any:
        return self.loss(*args)


def _to_tree(x: Any) -> Any:
    """A batch dataclass as a dict of its tensor fields (what vmap can map over)."""
    if dataclasses.is_dataclass(x):
        return {f.name: getattr(x, f.name) for f in dataclasses.fields(x) if getattr(x, f.name) is not None}
    return x


def _stack(items: Sequence[Any]) -> Any:
    first = items[0]
    if isinstance(first, dict):
        return {k: torch.stack([it[k] for it in items]) for k in first}
    return torch.stack(list(items))


def joint_call(learners: Sequence[Any], loss: str, args: Sequence[Sequence[Any]],
               modules: Callable[[Any], dict[str, nn.Module]]) -> tuple[torch.Tensor, ...]:
    """``getattr(learner, loss)(*args[k])`` for every replica k, each output stacked on a new
    leading replica axis. ``modules(learner)``: the modules (by name) the loss reads."""
    if len(learners) == 1:
        return tuple(out.unsqueeze(0) for out in getattr(learners[0], loss)(*args[0]))
    base = learners[0]
    fn = getattr(type(base), loss)  # the eager loss, also where ``compile`` replaced it on the instance
    kinds = [type(a) for a in args[0]]  # batch dataclasses are rebuilt inside from their fields
    module = _LossModule(modules(base), lambda *xs: fn(base, *(
        k(**x) if dataclasses.is_dataclass(k) else x for k, x in zip(kinds, xs))))
    names = [n for n, _ in module.named_parameters()]
    params = {n: torch.stack(ps) for n, ps in zip(names, zip(*(
        [p for _, p in _LossModule(modules(lrn), None).named_parameters()] for lrn in learners)))}
    columns = [_stack([_to_tree(a[i]) for a in args]) for i in range(len(args[0]))]

    def one(p: dict[str, torch.Tensor], *xs: Any) -> Any:
        return torch.func.functional_call(module, p, xs, strict=False, tie_weights=False)

    return tuple(torch.func.vmap(one)(params, *columns))


def joint_backward(loss: torch.Tensor, weights: Sequence[FlatParameters], only_these: bool = False) -> None:
    """Zero every replica's gradient, then one backward of the replicas' summed losses ``(K,)``;
    ``only_these``: gradients flow into these parameters alone."""
    for w in weights:
        w.zero_grad()
    loss.sum().backward(inputs=[p for w in weights for p in w.leaves] if only_these else None)
