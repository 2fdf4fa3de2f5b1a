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
from .actor_critic import ActorCriticLearner, saturated_fraction


@learners.register("facmac")
class FACMACLearner(ActorCriticLearner):
    def train(self, batch: TransitionBatch, t_env: int) -> dict[str, float]:
        # critic and mixer, eq. 46
        with torch.no_grad():
            next_actions = self.target_mac(batch.next_obs)
            next_q = self.mix(self.target_mixer, self.q_agents(self.target_critic, batch.next_obs, next_actions),
                              batch.next_state)[:, 0]
            y = self.bootstrap(batch, next_q)
        q = self.mix(self.mixer, self.q_agents(self.critic, batch.obs, batch.actions), batch.state)[:, 0]
        critic_loss = F.mse_loss(q, y)
        critic_norm = self.critic_step(critic_loss)

        # actors, eq. 47: maximise Q_tot with all actions from the current policies
        pi, z = self.mac.policy(batch.obs)
        q_pi = self.mix(self.mixer, self.q_agents(self.critic, batch.obs, pi), batch.state)[:, 0]
        actor_loss = self.actor_loss(q_pi, z)
        actor_norm = self.actor_step(actor_loss)

        self.update_targets()
        self.n_updates += 1
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "q_taken_mean": q.mean().item(),
                "critic_grad_norm": critic_norm, "actor_grad_norm": actor_norm, "actor_saturated": saturated_fraction(z)}
