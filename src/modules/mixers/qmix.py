"""QMIX mixer: a two-layer net whose weights come from hypernetworks of the state.

Q_tot = W2ᵀ · elu(W1ᵀ · Q + b1) + b2, with W1, W2 = |hyper(s)| so that ∂Q_tot/∂Q_a ≥ 0 (eq. 42).
``monotonic=False`` drops the abs, as FACMAC allows. ``copies`` independent mixers (JAD3's two
approximations) run as one batched computation: every hypernetwork layer is a grouped layer
with one weight set per copy. The four hypernetworks' first layers all read the state, so they
run as one product on their weights side by side.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from ...registry import mixers
from ..grouped import GroupedLinear, laid_out_mlp
from ..grouping import AgentGroups


class _Hypernet(nn.Module):
    """state -> ``out`` values per copy: one linear layer, or two with a ReLU between."""

    def __init__(self, state_dim: int, out: int, layers: int, hidden: int, copies: AgentGroups) -> None:
        super().__init__()
        if layers not in (1, 2):
            raise ValueError(f"hypernet_layers: must be 1 or 2, got {layers}")
        dims = [state_dim, out] if layers == 1 else [state_dim, hidden, out]
        self.layers = nn.ModuleList(GroupedLinear(i, o, copies) for i, o in zip(dims[:-1], dims[1:]))

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        """``(K, M, S)`` (copy-major) -> ``(K, M, out)``."""
        return laid_out_mlp(self.layers, s)

    def after_first(self, h: torch.Tensor) -> torch.Tensor:
        """The layers after the first, on the first layer's output ``h``."""
        return h if len(self.layers) == 1 else laid_out_mlp(self.layers[1:], F.relu(h))


@mixers.register("qmix")
class QMixer(nn.Module):
    """``forward(agent_qs, states)``: with one copy ``(..., N)`` -> ``(..., 1)``; with K copies
    ``(..., K, N)`` -> ``(..., K)``; ``states`` is ``(..., S)`` either way."""

    # key_readers: the config keys it reads
    reads_keys = frozenset({"mixer_args"})
    each_step_alone = True  # Q_tot of a step reads that step only: any rows of steps can be mixed

    def __init__(self, n_agents: int, state_dim: int, mixing_embed_dim: int = 32, hypernet_layers: int = 1,
                 hypernet_embed: int = 64, monotonic: bool = True, copies: int = 1) -> None:
        super().__init__()
        self.n_agents, self.embed_dim, self.monotonic, self.copies = n_agents, mixing_embed_dim, monotonic, copies
        per_copy = AgentGroups("individual", copies)
        self.hyper_w1 = _Hypernet(state_dim, mixing_embed_dim * n_agents, hypernet_layers, hypernet_embed, per_copy)
        self.hyper_w2 = _Hypernet(state_dim, mixing_embed_dim, hypernet_layers, hypernet_embed, per_copy)
        self.hyper_b1 = _Hypernet(state_dim, mixing_embed_dim, 1, 0, per_copy)
        self.hyper_b2 = _Hypernet(state_dim, 1, 2, mixing_embed_dim, per_copy)
        self.hypernets = (self.hyper_w1, self.hyper_w2, self.hyper_b1, self.hyper_b2)

    def hypernetworks(self, s: torch.Tensor) -> list[torch.Tensor]:
        """W1, W2, b1, b2 from the states ``(K, M, S)``, each ``(K, M, out)``: the four first
        layers as one ``baddbmm``, then each network's own layers."""
        first = [h.layers[0] for h in self.hypernets]
        weight = torch.cat([f.weight for f in first], dim=-1)
        bias = torch.cat([f.bias for f in first], dim=-1)
        parts = torch.baddbmm(bias.unsqueeze(1), s, weight).split([f.out_features for f in first], dim=-1)
        return [h.after_first(part) for h, part in zip(self.hypernets, parts)]

    def forward(self, agent_qs: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        K, N, E = self.copies, self.n_agents, self.embed_dim
        qs = agent_qs.unsqueeze(-2) if K == 1 else agent_qs  # (..., K, N)
        lead = qs.shape[:-2]
        s = states.reshape(1, -1, states.shape[-1]).expand(K, -1, -1)  # (K, M, S): copy-major throughout
        q = qs.reshape(-1, K, N).transpose(0, 1).reshape(-1, 1, N)  # (K·M, 1, N)
        w1, w2, b1, b2 = self.hypernetworks(s)
        w1, w2 = w1.reshape(-1, N, E), w2.reshape(-1, E, 1)  # (K·M, N, E), (K·M, E, 1)
        if self.monotonic:
            w1, w2 = w1.abs(), w2.abs()
        hidden = F.elu(torch.bmm(q, w1) + b1.reshape(-1, 1, E))
        q_tot = torch.bmm(hidden, w2).view(K, -1) + b2.reshape(K, -1)  # (K, M)
        return q_tot.t().reshape(*lead, K)
