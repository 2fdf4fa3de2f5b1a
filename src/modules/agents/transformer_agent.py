"""TransfQMIX's transformer agent (thesis §5.4): self-attention over the observed entities and
one recurrent hidden token.

Tokens of agent a at step t: ``[h_{t-1}, e_1, …, e_k, (ā_{t-1})]`` where ``e_i = ent_i · Emb^O``
(eq. 48; one embedding shared by all entities) and, with ``obs_last_action``, ``ā_{t-1}`` is the
last action's one-hot through its own embedding: one extra token. The refined hidden token
``ĥ`` gives the Q-values (one linear layer) and is the next step's ``h_t``. No token's size
depends on the number of agents or entities, so the same weights run on any number of them.
All agents share the network and run as one batch of ``B·N`` token sequences.
"""
from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F

from ...components.live_steps import LiveSteps
from ...envs.base import EnvInfo
from ...errors import RunError
from ...registry import agents
from ..grouping import AgentGroups


class TransformerConfigError(RunError, ValueError):
    """A setting or env the transformer agent/mixer cannot work with: one line (a ``RunError``, so
    ``main.py`` prints it without a traceback)."""


VARIANTS = ("thesis", "standard")


class _Block(nn.Module):
    """x ← LN(x + MHA(queries of x, keys and values of m)); x ← LN(x + W_2 relu(W_1 x)) (post-norm).

    ``standard``: heads of ``embed / heads`` features, one projection of x for queries, keys and
    values (m = x). ``thesis`` (the TransfQMIX code the thesis ran): every head ``embed`` wide,
    bias-free projections, and the keys and values of every block from the first block's input m.
    """

    def __init__(self, embed: int, heads: int, ff_mult: int, variant: str) -> None:
        super().__init__()
        self.heads = heads
        self.head_dim = embed if variant == "thesis" else embed // heads
        width = heads * self.head_dim
        if variant == "thesis":
            self.qkv = None
            self.q, self.kv = nn.Linear(embed, width, bias=False), nn.Linear(embed, 2 * width, bias=False)
        else:
            self.qkv = nn.Linear(embed, 3 * embed)
        self.out = nn.Linear(width, embed)
        self.norm1, self.norm2 = nn.LayerNorm(embed), nn.LayerNorm(embed)
        self.ff1, self.ff2 = nn.Linear(embed, ff_mult * embed), nn.Linear(ff_mult * embed, embed)

    def forward(self, x: torch.Tensor, memory: torch.Tensor, n_out: int | None = None) -> torch.Tensor:
        """``x (M, L, E)`` -> ``(M, n_out or L, E)``: with ``n_out`` only the first ``n_out`` tokens
        are queries (their outputs are the same as without it; the others are not computed)."""
        M, L, _ = x.shape
        H, d = self.heads, self.head_dim
        x_out = x if n_out is None else x[:, :n_out]
        n = x_out.shape[1]
        if self.qkv is not None:
            q, k, v = self.qkv(x).view(M, L, 3, H, d).permute(2, 0, 3, 1, 4)
            q = q[:, :, :n]
        else:
            q = self.q(x_out).view(M, n, H, d).transpose(1, 2)
            k, v = self.kv(memory).view(M, memory.shape[1], 2, H, d).permute(2, 0, 3, 1, 4)
        att = F.scaled_dot_product_attention(q, k, v)  # softmax(q kᵀ / √d) v per head: (M, H, n, d)
        x = self.norm1(x_out + self.out(att.transpose(1, 2).reshape(M, n, H * d)))
        return self.norm2(x + self.ff2(F.relu(self.ff1(x))))


class TokenTransformer(nn.Module):
    """``blocks`` post-norm encoder blocks: multi-head attention, add & norm, ReLU MLP of width
    ``ff_mult · embed``, add & norm (no dropout, no positional encoding: tokens are a set). The
    ``variant`` (``_Block``) says how the heads and the keys are formed."""

    def __init__(self, embed: int, heads: int, blocks: int, ff_mult: int, variant: str = "thesis") -> None:
        super().__init__()
        if variant not in VARIANTS:
            raise TransformerConfigError(f"transf_variant: must be one of {', '.join(VARIANTS)}, got {variant!r}")
        if variant == "standard" and embed % heads:
            raise TransformerConfigError(f"transf_embed: must be a multiple of transf_heads ({heads}), got {embed}")
        self.variant = variant
        self.layers = nn.ModuleList(_Block(embed, heads, ff_mult, variant) for _ in range(blocks))

    def forward(self, x: torch.Tensor, n_out: int | None = None) -> torch.Tensor:
        """``(M, L, E)`` -> ``(M, L, E)``, or only the first ``n_out`` tokens ``(M, n_out, E)``: the
        last block then computes no other token's output (the caller reads none). In ``thesis``
        every block does so: its keys and values come from the first block's input, so another
        token's output of an earlier block would only be the query of its own unread output."""
        memory, last = x, len(self.layers) - 1
        thesis = self.variant == "thesis"
        for i, layer in enumerate(self.layers):
            x = layer(x, memory if thesis else x, n_out if thesis or i == last else None)
        return x


def transformer_sizes(cfg: Any) -> dict[str, Any]:
    """The ``transf_*`` config keys as constructor arguments (the agent and the mixer share them)."""
    return {"embed": int(cfg.transf_embed), "heads": int(cfg.transf_heads), "blocks": int(cfg.transf_blocks),
            "ff_mult": int(cfg.transf_ff_mult), "variant": str(cfg.transf_variant)}


@agents.register("transformer")
class TransformerAgent(nn.Module):
    """Q-values of every agent at once; inputs ``(..., n_agents, k·z [+ n_actions])``: the flat
    observation of ``k`` entities of ``z`` features, then the last action's one-hot if used."""

    # key_readers: the config keys it reads
    reads_keys = frozenset({"agent_groups", "obs_agent_id", "obs_last_action", "transf_embed", "transf_heads",
        "transf_blocks", "transf_ff_mult", "transf_variant"})

    def __init__(self, entity_dim: int, n_actions: int, n_agents: int, last_action: bool = True,
                 embed: int = 32, heads: int = 4, blocks: int = 2, ff_mult: int = 4, variant: str = "thesis") -> None:
        super().__init__()
        self.entity_dim, self.n_actions, self.hidden_dim = entity_dim, n_actions, embed
        self.n_agents = n_agents  # only for init_hidden: not in the state dict
        self.last_action = last_action
        self.embed_entity = nn.Linear(entity_dim, embed)  # Emb^O (eq. 48)
        self.embed_action = nn.Linear(n_actions, embed) if last_action else None
        self.transformer = TokenTransformer(embed, heads, blocks, ff_mult, variant)
        self.q_head = nn.Linear(embed, n_actions)

    @classmethod
    def check_env(cls, info: EnvInfo, cfg: Any) -> None:
        """One-line errors for what this agent cannot honour (run by the config check, before a run starts)."""
        if info.obs_entity_dim <= 0:
            raise TransformerConfigError("agent: transformer needs an env that declares its observation entities "
                                         "(EnvInfo.obs_entity_dim); this env declares none")
        if info.obs_shape % info.obs_entity_dim:
            raise TransformerConfigError(f"EnvInfo.obs_entity_dim: {info.obs_entity_dim} does not divide obs_shape "
                                         f"{info.obs_shape}")
        if AgentGroups(cfg.get("agent_groups", "shared"), info.n_agents, "agent_groups").n_groups != 1:
            raise TransformerConfigError("agent_groups: the transformer agent is one network shared by all agents; "
                                         "use 'shared'")
        if cfg.get("obs_agent_id"):
            raise TransformerConfigError("obs_agent_id: the transformer agent takes no agent id (its size would depend "
                                         "on n_agents); set it to false")

    @classmethod
    def from_config(cls, input_dim: int, n_actions: int, groups: AgentGroups, info: EnvInfo,
                    cfg: Any) -> "TransformerAgent":
        """Build from the run config (``check_env`` first)."""
        cls.check_env(info, cfg)
        assert input_dim == info.obs_shape + n_actions * bool(cfg.obs_last_action), input_dim
        return cls(info.obs_entity_dim, n_actions, info.n_agents, bool(cfg.obs_last_action), **transformer_sizes(cfg))

    def init_hidden(self, batch_size: int) -> torch.Tensor:
        return self.q_head.weight.new_zeros(batch_size, self.n_agents, self.hidden_dim)  # h_0 = 0

    def _embed(self, inputs: torch.Tensor) -> torch.Tensor:
        """``(..., in)`` -> entity (and last-action) tokens ``(..., L, E)``."""
        n_obs = inputs.shape[-1] - self.n_actions * self.last_action
        entities = inputs[..., :n_obs].unflatten(-1, (-1, self.entity_dim))  # O^a_t: (..., k, z), eq. 48
        tokens = self.embed_entity(entities)
        if self.embed_action is not None:
            tokens = torch.cat([tokens, self.embed_action(inputs[..., n_obs:]).unsqueeze(-2)], dim=-2)
        return tokens

    def _step(self, tokens: torch.Tensor, hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``tokens (M, L, E)``, ``hidden (M, E)`` -> ``q (M, A)``, ``ĥ (M, E)``."""
        h = self.transformer(torch.cat([hidden.unsqueeze(1), tokens], dim=1), n_out=1)[:, 0]  # ĥ
        return self.q_head(h), h

    def forward(self, inputs: torch.Tensor, hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step: ``inputs (B, N, in)``, ``hidden (B, N, E)`` -> ``q (B, N, A)``, new hidden."""
        lead = inputs.shape[:-1]
        tokens = self._embed(inputs).flatten(0, -3)
        q, h = self._step(tokens, hidden.reshape(-1, self.hidden_dim))
        return q.view(*lead, -1), h.view(*lead, -1)

    def forward_sequence(self, inputs: torch.Tensor, hidden: torch.Tensor, live: LiveSteps | None = None,
                         return_hidden: bool = False) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """Whole episodes from their start: ``inputs (B, T, N, in)`` -> ``q (B, T, N, A)`` (and, with
        ``return_hidden``, the hidden tokens ``h_t`` after each step, ``(B, T, N, E)``). With ``live``
        only the steps each episode has, the batch shrinking as episodes end (zeros elsewhere)."""
        B, T, N, _ = inputs.shape
        live = live or LiveSteps(torch.full((B,), T, device="cpu"), T, inputs.device)
        tokens = self._embed(live.pack(inputs)).flatten(0, 1)  # all live steps' embeddings at once: (P·N, L, E)

        def step(step_tokens: torch.Tensor, h: torch.Tensor) -> tuple[tuple[torch.Tensor, torch.Tensor], torch.Tensor]:
            q, h = self._step(step_tokens, h)  # the step's running episodes' agents as one batch
            return (q, h), h
        q, h = live.scan(step, [tokens], live.sort(hidden).flatten(0, 1), rows=N)
        q = live.unpack(q.view(-1, N, self.n_actions))
        return (q, live.unpack(h.view(-1, N, self.hidden_dim))) if return_hidden else q
