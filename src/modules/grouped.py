"""Layers whose weights are shared by groups of agents, run as one batched computation.

Inputs have the agent axis second to last: ``(..., n_agents, features)``. With one group a
layer is a plain linear map; with several, all groups run in a single ``torch.baddbmm`` (never
a Python loop over agents), see ``GroupedLinear``.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import torch
import torch.nn as nn
import torch.nn.functional as F

from ..components.live_steps import LiveSteps
from .grouping import AgentGroups


def _block_size(groups: AgentGroups) -> int:
    """``k`` when group ``g`` is exactly agents ``g·k .. g·k + k − 1`` (shared, individual, copies of
    either), else 0."""
    n = groups.index.numel()
    k = n // groups.n_groups
    blocks = [list(range(g * k, (g + 1) * k)) for g in range(groups.n_groups)]
    return k if k * groups.n_groups == n and groups.groups == blocks else 0


class GroupedLinear(nn.Module):
    """``y[..., a, :] = x[..., a, :] @ W[g(a)] + b[g(a)]`` for agent ``a`` in group ``g(a)``.

    With several groups, inputs are moved once into a batched layout (``to_layout``), every layer
    runs as one ``baddbmm`` there (``forward_laid_out``), and the result moves back once
    (``from_layout``); ``grouped_mlp`` chains layers that way. When the groups are contiguous
    blocks of agents of one size (shared copies, individual), the layout is ``(G, M·k, in)`` and
    the weights are used as they are; otherwise it is ``(n_agents, M, in)`` with each agent
    gathering its group's weights. An input of fewer agents than the groups cover is read as
    the first ones (a critic's first approximations, ``AgentCritic(copies=...)``).
    """

    def __init__(self, in_features: int, out_features: int, groups: AgentGroups, bias: bool = True) -> None:
        super().__init__()
        self.in_features, self.out_features = in_features, out_features
        self.register_buffer("group_index", groups.index.clone(), persistent=False)
        self.n_groups = groups.n_groups
        self.block = _block_size(groups)
        self.weight = nn.Parameter(torch.empty(groups.n_groups, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(groups.n_groups, out_features)) if bias else None
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation
        nn.init.uniform_(self.weight, -bound, bound)
        if self.bias is not None:
            nn.init.uniform_(self.bias, -bound, bound)

    def to_layout(self, x: torch.Tensor) -> torch.Tensor:
        """``(..., n_agents, f)`` -> the batched layout of ``forward_laid_out``."""
        n, f = x.shape[-2:]
        if self.block:
            g = n // self.block
            return x.reshape(-1, g, self.block, f).transpose(0, 1).reshape(g, -1, f)
        return x.reshape(-1, n, f).transpose(0, 1)

    def from_layout(self, y: torch.Tensor, lead: torch.Size) -> torch.Tensor:
        """The inverse of ``to_layout``; ``lead`` is the input's shape before the agent axis."""
        f = y.shape[-1]
        if self.block:
            n = y.shape[0] * self.block
            y = y.reshape(y.shape[0], -1, self.block, f).transpose(0, 1)
        else:
            n = y.shape[0]
            y = y.transpose(0, 1)
        return y.reshape(*lead, n, f)

    def forward_laid_out(self, x: torch.Tensor) -> torch.Tensor:
        rows = x.shape[0]  # groups (block layout) or agents; fewer than all: the first ones
        if self.block:
            w = self.weight if rows == self.n_groups else self.weight[:rows]
            b = self.bias if self.bias is None or rows == self.n_groups else self.bias[:rows]
        else:
            index = self.group_index if rows == self.group_index.numel() else self.group_index[:rows]
            w = self.weight[index]
            b = None if self.bias is None else self.bias[index]
        return torch.bmm(x, w) if b is None else torch.baddbmm(b.unsqueeze(1), x, w)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return grouped_mlp([self], x)


def grouped_mlp(layers: Sequence[GroupedLinear], x: torch.Tensor,
                activation: Callable[[torch.Tensor], torch.Tensor] = F.relu) -> torch.Tensor:
    """``layers[-1](act(... act(layers[0](x))))`` with the layout changed only at the ends.

    All layers must share the first layer's groups.
    """
    if layers[0].n_groups == 1:  # plain linear maps on a 2-D view: bias fused into addmm
        lead, h = x.shape[:-1], x.reshape(-1, x.shape[-1])
        for i, layer in enumerate(layers):
            h = h if i == 0 else activation(h)
            h = h @ layer.weight[0] if layer.bias is None else torch.addmm(layer.bias[0], h, layer.weight[0])
        return h.view(*lead, h.shape[-1])
    return layers[0].from_layout(laid_out_mlp(layers, layers[0].to_layout(x), activation), x.shape[:-2])


def laid_out_mlp(layers: Sequence[GroupedLinear], h: torch.Tensor,
                 activation: Callable[[torch.Tensor], torch.Tensor] = F.relu) -> torch.Tensor:
    """The layers with ``activation`` between them on an input already in the batched layout."""
    for i, layer in enumerate(layers):
        h = layer.forward_laid_out(h if i == 0 else activation(h))
    return h


def _gru_update(gi: torch.Tensor, gh: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """PyTorch's GRU equations from the input and hidden projections ``gi``, ``gh`` (r, z, n blocks):
    r, z = σ(gi_rz + gh_rz); n = tanh(gi_n + r ⊙ gh_n); h' = (1 − z) ⊙ n + z ⊙ h = lerp(n, h, z).
    Six ops a step (r and z in one sigmoid, ``addcmul``, ``lerp``): 1.1x faster QMIX live updates
    than the equations written term by term."""
    blocks = [2 * h.shape[-1], h.shape[-1]]  # split, not slices: a slice's backward zero-fills a full-size gradient
    gi_rz, gi_n = gi.split(blocks, dim=-1)
    gh_rz, gh_n = gh.split(blocks, dim=-1)
    r, z = torch.sigmoid(gi_rz + gh_rz).chunk(2, dim=-1)
    n = torch.tanh(torch.addcmul(gi_n, r, gh_n))
    return torch.lerp(n, h, z)


class GroupedGRUCell(nn.Module):
    """A GRU cell (PyTorch's equations) with grouped weights; ``h`` is ``(..., n_agents, hidden)``."""

    def __init__(self, input_size: int, hidden_size: int, groups: AgentGroups) -> None:
        super().__init__()
        self.hidden_size = hidden_size
        self.ih = GroupedLinear(input_size, 3 * hidden_size, groups)
        self.hh = GroupedLinear(hidden_size, 3 * hidden_size, groups)
        bound = 1.0 / math.sqrt(hidden_size)  # nn.GRUCell's initialisation
        for p in self.parameters():
            nn.init.uniform_(p, -bound, bound)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        if self.ih.n_groups == 1:  # one fused kernel
            lead = h.shape[:-1]
            return torch.gru_cell(x.reshape(-1, x.shape[-1]), h.reshape(-1, self.hidden_size),
                                  self.ih.weight[0].t(), self.hh.weight[0].t(),
                                  self.ih.bias[0], self.hh.bias[0]).reshape(*lead, self.hidden_size)
        return _gru_update(self.ih(x), self.hh(h), h)

    def sequence(self, x: torch.Tensor, h0: torch.Tensor) -> torch.Tensor:
        """Run over time: ``x`` is ``(B, T, n_agents, in)``; returns hidden states ``(B, T, n_agents, H)``."""
        B, T, N, _ = x.shape
        if self.ih.n_groups == 1:  # PyTorch's fused multi-step GRU
            xs = x.transpose(1, 2).reshape(B * N, T, -1)
            params = [self.ih.weight[0].t(), self.hh.weight[0].t(), self.ih.bias[0], self.hh.bias[0]]
            out, _ = torch.gru(xs, h0.reshape(1, B * N, self.hidden_size), params, True, 1, 0.0,
                               self.training, False, True)
            return out.reshape(B, N, T, self.hidden_size).transpose(1, 2)
        # several groups: stay in the batched layout for all T steps (one baddbmm per step); the
        # input projections of every step at once, split with unbind (whose backward stacks the
        # steps' gradients once; indexing would build a full-size gradient for every step)
        rows = self.ih.to_layout(x.transpose(0, 1))  # time-major rows, so each step is one slice
        gi = self.ih.forward_laid_out(rows).view(rows.shape[0], T, -1, 3 * self.hidden_size).unbind(1)
        h, outs = self.hh.to_layout(h0), []
        for t in range(T):
            h = _gru_update(gi[t], self.hh.forward_laid_out(h), h)
            outs.append(h)
        hs = torch.stack(outs, dim=1).view(h.shape[0], -1, self.hidden_size)
        return self.hh.from_layout(hs, torch.Size((T, B))).transpose(0, 1)

    def packed_sequence(self, x: torch.Tensor, h0: torch.Tensor, live: LiveSteps) -> torch.Tensor:
        """``sequence`` on the live steps only: ``x`` packed ``(P, n_agents, in)`` (``live.pack``),
        ``h0 (B, n_agents, H)``; returns the hidden states packed, ``(P, n_agents, H)``. At step t
        only the episodes still running are computed (a shrinking batch)."""
        P, N, _ = x.shape
        h0 = live.sort(h0)
        if self.ih.n_groups == 1:  # plain maps on rows: N per episode and step
            w_hh, b_hh = self.hh.weight[0], self.hh.bias[0]
            gi = torch.addmm(self.ih.bias[0], x.reshape(P * N, -1), self.ih.weight[0])  # every live step at once

            def step(gi_t: torch.Tensor, h: torch.Tensor) -> tuple[tuple[torch.Tensor], torch.Tensor]:
                h = _gru_update(gi_t, torch.addmm(b_hh, h, w_hh), h)
                return (h,), h
            hs, = live.scan(step, [gi], h0.reshape(-1, self.hidden_size), dim=0, rows=N)
            return hs.view(P, N, self.hidden_size)
        # several groups: the batched layout's rows of one step are contiguous, ``per`` per episode
        per = self.ih.block or 1
        gi = self.ih.forward_laid_out(self.ih.to_layout(x))  # every live step's input projection at once

        def step(gi_t: torch.Tensor, h: torch.Tensor) -> tuple[tuple[torch.Tensor], torch.Tensor]:
            h = _gru_update(gi_t, self.hh.forward_laid_out(h), h)
            return (h,), h
        hs, = live.scan(step, [gi], self.hh.to_layout(h0), dim=1, rows=per)
        return self.hh.from_layout(hs, torch.Size((P,)))
