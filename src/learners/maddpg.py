"""MADDPG (thesis §5.2) for a cooperative task: one centralised critic Q(s, u_1..u_N).

    critic (eq. 44): L(φ) = E[(Q(s, u; φ) − y)²],  y = r + γ (1 − terminated) Q(s', π'(o'); φ_targ)
    actor  (eq. 45): J(θ_a) = E[Q(s, u_1, ..., π_a(o_a), ..., u_N)], the other agents' u from the buffer
The thesis writes eq. 45 with the target critic; as in the MADDPG paper we use the online one.
"""
from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F

from ..components.transition_buffer import TransitionBatch
from ..envs.base import EnvInfo
from ..registry import critics, learners
from .actor_critic import ActorCriticLearner


def own_action_joint(buffer_actions: torch.Tensor, policy_actions: torch.Tensor) -> torch.Tensor:
    """``(B, N, A)`` x2 -> ``(B, N, N·A)``: row a is the buffer's joint action with u_a = π_a(o_a)."""
    n = buffer_actions.shape[1]
    eye = torch.eye(n, dtype=buffer_actions.dtype, device=buffer_actions.device).unsqueeze(-1)  # (N, N, 1): row a selects agent a
    joint = buffer_actions.unsqueeze(1) * (1 - eye) + policy_actions.unsqueeze(1) * eye  # (B, N, N, A)
    return joint.flatten(-2)


@learners.register("maddpg")
class MADDPGLearner(ActorCriticLearner):
    needs_mixer = "none"  # one central critic of all actions
    transferable = {"mac": "actor_groups", "target_mac": "actor_groups"}  # the central critic reads all N actions

    def build_critic(self, mac: Any, info: EnvInfo, cfg: Any) -> tuple[nn.Module, None]:
        """One central critic Q(s, u_1..u_N); no mixer."""
        return critics.get(cfg.critic)(info.state_shape, info.n_agents * info.n_actions,
                                       hidden_dim=cfg.critic_hidden_dim), None

    def critic_loss(self, batch: TransitionBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """eq. 44."""
        with torch.no_grad():
            next_actions = self.target_mac(batch.next_obs).flatten(-2)
            y = self.bootstrap(batch, self.target_critic(batch.next_state, next_actions).squeeze(-1))
        q = self.critic(batch.state, batch.actions.flatten(-2)).squeeze(-1)
        return F.mse_loss(q, y), q.detach()

    def actor_objective(self, batch: TransitionBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """eq. 45: Q(s, u) with agent a's own action from its policy, the others' from the buffer,
        ``(B, N)``; and the pre-tanh z."""
        pi, z = self.mac.policy(batch.obs)
        joint = own_action_joint(batch.actions, pi)  # (B, N, N·A)
        state = batch.state.unsqueeze(1).expand(-1, self.info.n_agents, -1)
        return self.critic(state, joint), z
