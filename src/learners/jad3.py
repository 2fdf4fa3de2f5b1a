"""JAD3 (thesis §6): FACMAC plus TD3's fixes.

Two complete critic+mixer approximations j = 1, 2 (eq. 53):
    L(φ_j) = E[(y_tot − Q_tot_j(τ, u, s; φ_j))²]
    y_tot  = r + γ (1 − terminated) min_k Q_tot_k(τ', π(τ'; θ_targ) + ξ, s'; φ_targ_k),
    ξ ~ clip(N(0, σ_target,t), −c, c),   σ_target decayed linearly.
Every ``policy_delay`` critic updates, the actors and all targets are updated; the actor
maximises (eq. 54) min_j Q_a_j(τ_a, π_a(τ_a)) (``actor_update: individual``) or
min_j Q_tot_j(τ, π(τ), s) (``joint``); ``actor_min: false`` uses approximation 1 only (TD3 style).
"""
from __future__ import annotations

from typing import Any, Mapping

import torch
import torch.nn.functional as F

from ..components.transition_buffer import TransitionBatch
from ..envs.base import EnvInfo
from ..registry import learners
from ..utils.device import draw
from ..utils.schedules import LinearSchedule, sigma_schedule
from .actor_critic import ActorCriticLearner, saturated_fraction


def target_policy_noise(actions: torch.Tensor, sigma: float, clip: float, generator: torch.Generator) -> torch.Tensor:
    """ξ ~ clip(N(0, σ), −c, c), one draw per action entry."""
    return (draw(torch.randn, actions.shape, generator=generator, device=actions.device) * sigma).clamp(-clip, clip)


@learners.register("jad3")
class JAD3Learner(ActorCriticLearner):
    n_approx = 2
    # key_readers: the config keys it reads
    reads_keys = frozenset({"actor_min", "actor_update", "critic_clip_per_approximation", "policy_delay",
        "policy_delay_first", "target_noise_clip", "target_sigma_clock", "target_sigma_start",
        "target_sigma_finish", "target_sigma_anneal_time", "sigma_schedule", "sigma_anneal_time", "start_steps"})

    @classmethod
    def check_config(cls, cfg: Mapping[str, Any]) -> None:
        """Settings JAD3 cannot run with (called by the config check, before a run starts)."""
        if cfg["actor_update"] == "joint" and not cfg["mixer"]:
            raise ValueError("actor_update: 'joint' needs a mixer (set mixer)")
        if cfg.get("critic_clip_per_approximation") and cfg.get("critic") != "agent":
            raise ValueError(f"critic_clip_per_approximation: needs the per-agent critic (critic: agent), "
                             f"not '{cfg.get('critic')}'")

    def __init__(self, mac: Any, info: EnvInfo, cfg: Any) -> None:
        self.check_config(cfg)
        super().__init__(mac, info, cfg)
        # critic_updates: the thesis's use_training_steps_to_compute_target_noise
        self.sigma_by_updates = cfg.target_sigma_clock == "critic_updates"
        if self.sigma_by_updates:
            self.target_sigma = LinearSchedule(cfg.target_sigma_start, cfg.target_sigma_finish,
                                               int(cfg.target_sigma_anneal_time))
        else:
            self.target_sigma = sigma_schedule(cfg.target_sigma_start, cfg.target_sigma_finish, cfg)
        self.generator = torch.Generator().manual_seed(int(cfg.seed) + 1)
        self.n_critic_updates = 0
        # one clip over both critics and mixers (the thesis's code), or one per approximation
        self.critic_parts = self.critic_weights.copy_index(self.n_approx) if cfg.critic_clip_per_approximation else None

    def target_sigma_now(self, t_env: int) -> float:
        """σ_target at this update: read at the env step count, or (``target_sigma_clock:
        critic_updates``) at the number of critic updates done before it."""
        return self.target_sigma(self.n_critic_updates if self.sigma_by_updates else t_env)

    def target_noise(self, batch: TransitionBatch, t_env: int) -> torch.Tensor:
        """ξ ~ clip(N(0, σ_target,t), −c, c) for every target action."""
        return target_policy_noise(batch.actions, self.target_sigma_now(t_env), self.cfg.target_noise_clip,
                                   self.generator)

    def critic_target(self, batch: TransitionBatch, xi: torch.Tensor) -> torch.Tensor:
        """y_tot of eq. 53 (or y_a without a mixer): min over the two target approximations."""
        with torch.no_grad():
            next_actions = self.mac.clip(self.target_mac(batch.next_obs) + xi)
            next_q = self.mix(self.target_mixer, self.q_agents(self.target_critic, batch.next_obs, next_actions),
                              batch.next_state)  # (B, 2[, N])
            return self.bootstrap(batch, next_q.min(dim=1).values)

    def critic_loss(self, batch: TransitionBatch, xi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """eq. 53: both approximations regress on the one target."""
        y = self.critic_target(batch, xi)
        q = self.mix(self.mixer, self.q_agents(self.critic, batch.obs, batch.actions), batch.state)  # (B, 2[, N])
        return F.mse_loss(q[:, 0], y) + F.mse_loss(q[:, 1], y), q.detach()

    def actor_objective(self, batch: TransitionBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """eq. 54: min over approximations of Q_a (individual) or Q_tot (joint) at π(τ); and the
        policy's pre-tanh output."""
        pi, z = self.mac.policy(batch.obs)
        joint = self.cfg.actor_update == "joint"
        # Q_a of both approximations (B, 2, N); of approximation 1 alone where only it is read
        q = self.q_agents(self.critic, batch.obs, pi, None if self.cfg.actor_min or joint else 1)
        if joint:
            q = self.mix(self.mixer, q, batch.state)  # (B, 2)
        return (q.min(dim=1).values if self.cfg.actor_min else q[:, 0]), z

    def actor_update_due(self) -> bool:
        """After critic update k (1, 2, ...): the actor and targets update at k = d, 2d, ... or, with
        ``policy_delay_first``, at k = 1, d + 1, 2d + 1, ... (the thesis's code: the first update
        includes them)."""
        k = self.n_critic_updates - 1 if self.cfg.policy_delay_first else self.n_critic_updates
        return k % int(self.cfg.policy_delay) == 0

    def train(self, batch: TransitionBatch, t_env: int) -> dict[str, float]:
        """A critic step; every ``policy_delay``-th one also an actor step and the Polyak update.
        The actor stats come with the updates that stepped the actor only."""
        xi = self.target_noise(batch, t_env)  # ξ ~ clip(N(0, σ_target,t), −c, c)
        critic_loss, q = self.critic_loss(batch, xi)  # eq. 53
        critic_norm = self.critic_weights.grad_step(self.critic_optimiser, critic_loss, self.cfg.critic_grad_norm_clip,
                                                    parts=self.critic_parts)
        stats = {"critic_loss": critic_loss.item(), "q_taken_mean": q.mean().item(),
                 "critic_grad_norm": critic_norm, "target_sigma": self.target_sigma_now(t_env)}
        self.n_critic_updates += 1
        if self.actor_update_due():  # the delayed actor and target updates
            actor_loss, z = self.policy_loss(batch)  # eq. 54
            actor_norm = self.actor_weights.grad_step(self.actor_optimiser, actor_loss, self.cfg.actor_grad_norm_clip,
                                                      only_these=True)
            self.update_targets()
            stats.update(actor_loss=actor_loss.item(), actor_grad_norm=actor_norm,
                         actor_saturated=saturated_fraction(z))
        self.n_updates += 1
        return stats

    def state_dict(self) -> dict:
        return {**super().state_dict(), "n_critic_updates": self.n_critic_updates}

    def load_state_dict(self, d: dict) -> None:
        super().load_state_dict(d)
        self.n_critic_updates = d["n_critic_updates"]
