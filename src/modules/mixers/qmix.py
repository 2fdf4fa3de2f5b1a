"""QMIX mixer: a two-layer net whose weights come from hypernetworks of the state.

Q_tot = W2ᵀ · elu(W1ᵀ · Q + b1) + b2, with W1, W2 = |hyper(s)| so that ∂Q_tot/∂Q_a ≥ 0 (eq. 42).
``monotonic=False`` drops the abs, as FACMAC allows.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from ...registry import mixers


def _hypernet(state_dim: int, out: int, layers: int, hidden: int) -> nn.Module:
    if layers == 1:
        return nn.Linear(state_dim, out)
    if layers == 2:
        return nn.Sequential(nn.Linear(state_dim, hidden), nn.ReLU(), nn.Linear(hidden, out))
    raise ValueError(f"hypernet_layers: must be 1 or 2, got {layers}")


@mixers.register("qmix")
class QMixer(nn.Module):
    def __init__(self, n_agents: int, state_dim: int, mixing_embed_dim: int = 32,
                 hypernet_layers: int = 1, hypernet_embed: int = 64, monotonic: bool = True) -> None:
        super().__init__()
        self.n_agents, self.embed_dim, self.monotonic = n_agents, mixing_embed_dim, monotonic
        self.hyper_w1 = _hypernet(state_dim, mixing_embed_dim * n_agents, hypernet_layers, hypernet_embed)
        self.hyper_w2 = _hypernet(state_dim, mixing_embed_dim, hypernet_layers, hypernet_embed)
        self.hyper_b1 = nn.Linear(state_dim, mixing_embed_dim)
        self.hyper_b2 = nn.Sequential(nn.Linear(state_dim, mixing_embed_dim), nn.ReLU(),
                                      nn.Linear(mixing_embed_dim, 1))

    def forward(self, agent_qs: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        """``agent_qs (..., N)``, ``states (..., S)`` -> ``Q_tot (..., 1)``."""
        lead = agent_qs.shape[:-1]
        qs = agent_qs.reshape(-1, 1, self.n_agents)
        s = states.reshape(-1, states.shape[-1])
        w1 = self.hyper_w1(s).view(-1, self.n_agents, self.embed_dim)
        w2 = self.hyper_w2(s).view(-1, self.embed_dim, 1)
        if self.monotonic:
            w1, w2 = w1.abs(), w2.abs()
        hidden = F.elu(torch.bmm(qs, w1) + self.hyper_b1(s).unsqueeze(1))
        q_tot = torch.bmm(hidden, w2) + self.hyper_b2(s).unsqueeze(1)
        return q_tot.view(*lead, 1)
