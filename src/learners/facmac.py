"""FACMAC (thesis §5.3): per-agent critics mixed into Q_tot; actors updated together through Q_tot.

    critic (eq. 46):  L(φ) = E[(y_tot − Q_tot(τ, u, s; φ))²],
                      y_tot = r + γ (1 − terminated) Q_tot(τ', π(τ'; θ_targ), s'; φ_targ)
    actor  (eq. 47):  J(θ) = E[Q_tot(τ, π_1(τ_1), ..., π_N(τ_N), s; φ)]   (every action from the current policies)
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from ..components.transition_buffer import TransitionBatch
from ..registry import learners
from .actor_critic import ActorCriticLearner


@learners.register("facmac")
class FACMACLearner(ActorCriticLearner):
    def critic_target(self, batch: TransitionBatch) -> torch.Tensor:
        """y_tot of eq. 46 (y_a without a mixer)."""
        with torch.no_grad():
            next_q = self.mix(self.target_mixer, self.q_agents(self.target_critic, batch.next_obs,
                                                               self.target_mac(batch.next_obs)), batch.next_state)
            return self.bootstrap(batch, next_q[:, 0])

    def critic_loss(self, batch: TransitionBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """eq. 46: critics and mixer regress Q_tot(τ, u, s) on y_tot."""
        q = self.mix(self.mixer, self.q_agents(self.critic, batch.obs, batch.actions), batch.state)[:, 0]
        return F.mse_loss(q, self.critic_target(batch)), q.detach()

    def actor_objective(self, batch: TransitionBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """eq. 47: Q_tot with every agent's action from its current policy; and the pre-tanh z."""
        pi, z = self.mac.policy(batch.obs)
        return self.mix(self.mixer, self.q_agents(self.critic, batch.obs, pi), batch.state)[:, 0], z
