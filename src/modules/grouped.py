"""Layers whose weights are shared by groups of agents, run as one batched computation.

Inputs have the agent axis second to last: ``(..., n_agents, features)``. With one group a
layer is a plain linear map; with several, each agent gathers its group's weights and all
agents run in a single ``torch.baddbmm`` (never a Python loop over agents).
"""
from __future__ import annotations

import math

import torch
import torch.nn as nn

from .grouping import AgentGroups


class GroupedLinear(nn.Module):
    """``y[..., a, :] = x[..., a, :] @ W[g(a)] + b[g(a)]`` for agent ``a`` in group ``g(a)``."""

    def __init__(self, in_features: int, out_features: int, groups: AgentGroups, bias: bool = True) -> None:
        super().__init__()
        self.in_features, self.out_features = in_features, out_features
        self.register_buffer("group_index", groups.index.clone(), persistent=False)
        self.n_groups = groups.n_groups
        self.weight = nn.Parameter(torch.empty(groups.n_groups, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(groups.n_groups, out_features)) if bias else None
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation
        nn.init.uniform_(self.weight, -bound, bound)
        if self.bias is not None:
            nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.n_groups == 1:
            y = x @ self.weight[0]
            return y + self.bias[0] if self.bias is not None else y
        *lead, n, f = x.shape
        xa = x.reshape(-1, n, f).transpose(0, 1)  # (n_agents, M, in)
        w = self.weight[self.group_index]  # (n_agents, in, out)
        if self.bias is not None:
            y = torch.baddbmm(self.bias[self.group_index].unsqueeze(1), xa, w)
        else:
            y = torch.bmm(xa, w)
        return y.transpose(0, 1).reshape(*lead, n, self.out_features)


def _gru_update(gi: torch.Tensor, gh: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """PyTorch's GRU equations from the input and hidden projections ``gi``, ``gh`` (r, z, n blocks)."""
    gi_r, gi_z, gi_n = gi.chunk(3, dim=-1)
    gh_r, gh_z, gh_n = gh.chunk(3, dim=-1)
    r = torch.sigmoid(gi_r + gh_r)
    z = torch.sigmoid(gi_z + gh_z)
    n = torch.tanh(gi_n + r * gh_n)
    return (1 - z) * n + z * h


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
        gi = self.ih(x)  # input projections for all steps at once
        outs, h = [], h0
        for t in range(T):
            h = _gru_update(gi[:, t], self.hh(h), h)
            outs.append(h)
        return torch.stack(outs, dim=1)
