"""TransfQMIX's transformer mixer (thesis §5.4): the mixing weights are read from tokens.

Tokens at step t: ``X_t = [h_t^1, …, h_t^N, w^{b1}_{t-1}, w^{W2}_{t-1}, w^{b2}_{t-1}, e_1, …, e_k]``:
the agents' hidden tokens, three weight tokens and the state entities ``e_i = ent_i · Emb^S``
(eq. 51). After the transformer (hats: refined tokens),

    Q_tot = elu(Q_A W1 + b1) W2 + b2   (eq. 52 with QMIX's ELU, eq. 42; |·| keeps ∂Q_tot/∂Q_a ≥ 0)

``variant: thesis`` (the TransfQMIX code the thesis ran): the tokens are the weights,
W1[a] = |ĥ^a|, b1 = ŵ^{b1}, W2 = |ŵ^{W2}|, b2 = relu(lin(ŵ^{b2})); the agents' hidden tokens
enter as they are and w_0 = 0 (so the three weight tokens stay equal, as there). ``standard``:
linear read-outs W1[a] = |lin(ĥ^a)|, b1 = lin(ŵ^{b1}), W2 = |lin(ŵ^{W2})|, b2 = lin(ŵ^{b2}), the
hidden tokens projected, and a learned token-type vector added to each weight token.

With ``recurrent`` the refined weight tokens ŵ are the next step's w; otherwise every step reads
the learned vectors alone (``standard`` only) and all steps run as one batch. No parameter
depends on N or k. Without agent hidden states (``agent_hidden=None``) each agent token is one
learned vector: W1 then weighs all agents alike.
"""
from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F

from ...components.live_steps import LiveSteps
from ...envs.base import EnvInfo
from ...registry import mixers
from ..agents.transformer_agent import TokenTransformer, TransformerConfigError, transformer_sizes


@mixers.register("transformer")
class TransformerMixer(nn.Module):
    """``forward(agent_qs (B, T, N), states (B, T, S), agent_hidden (B, T, N, H) | None, live) -> (B, T, 1)``."""

    takes_agent_hidden = True  # the Q-learner passes the agents' hidden tokens
    # key_readers: the config keys it reads
    reads_keys = frozenset({"transf_embed", "transf_heads", "transf_blocks", "transf_ff_mult", "transf_variant",
        "transf_mixer_recurrent"})
    takes_live_steps = True  # and which steps of the episodes are live

    def __init__(self, state_entity_dim: int, agent_hidden_dim: int, embed: int = 32, heads: int = 4,
                 blocks: int = 2, ff_mult: int = 4, recurrent: bool = True, variant: str = "thesis") -> None:
        super().__init__()
        if variant == "thesis" and not recurrent:
            raise TransformerConfigError("transf_mixer_recurrent: false needs transf_variant: standard (the thesis's "
                                         "mixer carries its weight tokens over time)")
        if variant == "thesis" and agent_hidden_dim != embed:
            raise TransformerConfigError(f"transf_variant: thesis reads the agents' hidden tokens as mixing weights: "
                                         f"their size ({agent_hidden_dim}) must equal transf_embed ({embed})")
        self.entity_dim, self.embed, self.recurrent, self.variant = state_entity_dim, embed, recurrent, variant
        self.embed_state = nn.Linear(state_entity_dim, embed)  # Emb^S (eq. 51)
        self.agent_token = nn.Parameter(torch.zeros(embed))  # stands for h^a when none is given
        self.transformer = TokenTransformer(embed, heads, blocks, ff_mult, variant)
        if variant == "thesis":
            self.b2 = nn.Linear(embed, 1)
        else:
            self.embed_hidden = nn.Linear(agent_hidden_dim, embed)
            self.weight_tokens = nn.Parameter(0.1 * torch.randn(3, embed))  # b1, W2, b2 token types
            self.w1, self.b1 = nn.Linear(embed, embed), nn.Linear(embed, embed)
            self.w2, self.b2 = nn.Linear(embed, embed), nn.Linear(embed, 1)

    @classmethod
    def check_env(cls, info: EnvInfo, cfg: Any) -> None:  # noqa: ARG003 - the config check's signature
        """One-line errors for envs this mixer cannot read (run by the config check, before a run starts)."""
        if info.state_entity_dim <= 0:
            raise TransformerConfigError("mixer: transformer needs an env that declares its state entities "
                                         "(EnvInfo.state_entity_dim); this env declares none")
        if info.state_shape % info.state_entity_dim:
            raise TransformerConfigError(f"EnvInfo.state_entity_dim: {info.state_entity_dim} does not divide "
                                         f"state_shape {info.state_shape}")

    @classmethod
    def from_config(cls, info: EnvInfo, cfg: Any) -> "TransformerMixer":
        cls.check_env(info, cfg)
        return cls(info.state_entity_dim, int(cfg.transf_embed), recurrent=bool(cfg.transf_mixer_recurrent),
                   **transformer_sizes(cfg))

    def _mix(self, qs: torch.Tensor, out: torch.Tensor, n: int) -> torch.Tensor:
        """``qs (M, N)`` and refined tokens ``out (M, L, E)`` -> ``Q_tot (M, 1)`` (eq. 52)."""
        if self.variant == "thesis":
            w1, b1, w2 = out[:, :n].abs(), out[:, n], out[:, n + 1].abs()  # (M, N, E), (M, E), (M, E)
            b2 = F.relu(self.b2(out[:, n + 2]))
        else:
            w1 = self.w1(out[:, :n]).abs()
            b1, w2, b2 = self.b1(out[:, n]), self.w2(out[:, n + 1]).abs(), self.b2(out[:, n + 2])
        hidden = F.elu(torch.bmm(qs.unsqueeze(1), w1).squeeze(1) + b1)  # (M, E)
        return (hidden * w2).sum(-1, keepdim=True) + b2

    def forward(self, agent_qs: torch.Tensor, states: torch.Tensor, agent_hidden: torch.Tensor | None = None,
                live: LiveSteps | None = None) -> torch.Tensor:
        """With ``live`` only the steps each episode has are mixed (the recurrent weight tokens of
        the episodes still running at each step); the others are zeros."""
        B, T, N = agent_qs.shape
        live = live or LiveSteps(torch.full((B,), T, device="cpu"), T, agent_qs.device)
        qs = live.pack(agent_qs)  # (P, N): the live steps, time-major
        ents = self.embed_state(live.pack(states).unflatten(-1, (-1, self.entity_dim)))  # (P, k, E)
        if agent_hidden is None:
            agents_tok = self.agent_token.expand(qs.shape[0], N, self.embed)
        else:
            hidden = live.pack(agent_hidden)
            agents_tok = hidden if self.variant == "thesis" else self.embed_hidden(hidden)  # (P, N, E)
        if not self.recurrent:  # every step at once
            w = self.weight_tokens.expand(qs.shape[0], 3, self.embed)
            x = torch.cat([agents_tok, w, ents], dim=1)
            return live.unpack(self._mix(qs, self.transformer(x, n_out=N + 3), N))
        token_type = 0 if self.variant == "thesis" else self.weight_tokens

        def step(a_t: torch.Tensor, e_t: torch.Tensor, q_t: torch.Tensor,
                 w: torch.Tensor) -> tuple[tuple[torch.Tensor], torch.Tensor]:
            out = self.transformer(torch.cat([a_t, w + token_type, e_t], dim=1), n_out=N + 3)  # entities' outputs unread
            return (self._mix(q_t, out, N),), out[:, N:N + 3]  # ŵ_t carries to step t + 1
        q_tot, = live.scan(step, [agents_tok, ents, qs], agent_qs.new_zeros(B, 3, self.embed))  # w_0 = 0
        return live.unpack(q_tot)
