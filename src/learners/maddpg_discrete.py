"""Discrete MADDPG (thesis §5.2, §7.1.4): Gumbel-softmax actors and one central critic Q(s, u_1..u_N).

Whole episodes (as QMIX); the actors are the Q-learner's recurrent agents, outputting logits.

    critic (eq. 44, TD(λ)): L(φ) = E[(Q(s_t, u_t; φ) − G_t^λ)²] over filled steps, with
        V_{t+1} = Q(s_{t+1}, onehot(argmax π'(τ_{t+1})); φ_targ)        greedy target actions
        G_t^λ  = r_t + γ (1 − terminated_t) [(1 − λ) V_{t+1} + λ G_{t+1}^λ]   (``td_lambda_target``)
    actor (eq. 45): J(θ) = E[Σ_a Q(s_t, u_1, ..., ũ_a, ..., u_N; φ)] with the others' u from the
        buffer and ũ_a = hard Gumbel-softmax(π_a(τ_a), τ) (straight-through: one-hot forward,
        softmax gradient). As in the MADDPG paper (and ``maddpg.py``), the online critic; with
        ``actor_logit_reg`` λ > 0 the actor loss adds λ·E[logits²] (off in the thesis's runs).

The actors and the critic run on the steps each episode has only (``live_steps``); the Gumbel
noise is still drawn for the whole padded batch, so a seed's draws do not depend on the lengths.
Soft (or hard) target updates of actors and critic after every update; one gradient-norm clip
(``grad_norm_clip``) for the actors and one for the critic; Adam with ε = ``optimizer_epsilon``.
"""
from __future__ import annotations

import copy
from typing import Any

import torch
import torch.nn.functional as F

from ..components.episode_buffer import EpisodeBatch
from ..components.gumbel import gumbel_softmax, mask_unavailable
from ..components.live_steps import each_live_step
from ..envs.base import EnvInfo
from ..registry import critics, learners
from ..utils.device import device_of
from .maddpg import own_action_joint
from .discrete_base import DiscreteLearner
from .targets import TargetUpdater, adam, grad_step, masked_mse, td_lambda_target


def greedy_one_hot(logits: torch.Tensor, avail: torch.Tensor) -> torch.Tensor:
    """``(..., A)`` logits -> one-hot of the best available action, ``(..., A)``."""
    return F.one_hot(mask_unavailable(logits, avail).argmax(-1), logits.shape[-1]).to(logits.dtype)


@learners.register("maddpg_discrete")
class MADDPGDiscreteLearner(DiscreteLearner):
    # contracts.Learner: Gumbel-softmax actors on whole episodes, one central critic (no mixer)
    buffer, controller_output = "episode", "agent_logits"
    # key_readers: the config keys it reads
    reads_keys = frozenset({"critic", "critic_hidden_dim", "critic_lr", "gumbel_temperature", "actor_logit_reg",
        "td_lambda"})
    transferable = {"mac": "agent_groups", "target_mac": "agent_groups"}  # the central critic reads all N actions

    def __init__(self, mac: Any, info: EnvInfo, cfg: Any) -> None:
        self.mac, self.info, self.cfg = mac, info, cfg
        self.n_agents, self.n_actions = info.n_agents, info.n_actions
        self.critic = critics.get(cfg.critic)(info.state_shape, self.n_agents * self.n_actions,
                                              hidden_dim=cfg.critic_hidden_dim).to(device_of(cfg))
        self.target_mac, self.target_critic = copy.deepcopy(mac), copy.deepcopy(self.critic)
        self.actor_params, self.critic_params = list(mac.parameters()), list(self.critic.parameters())
        self.actor_optimiser = adam(self.actor_params, cfg.lr, cfg.optimizer_epsilon)
        self.critic_optimiser = adam(self.critic_params, cfg.critic_lr, cfg.optimizer_epsilon)
        self.update_targets = TargetUpdater(cfg.target_update_mode, cfg.target_update_interval, cfg.target_tau)
        self.generator = torch.Generator().manual_seed(int(cfg.seed) + 1)  # Gumbel noise of the actor loss
        self.n_updates = 0

    # --- the two losses --------------------------------------------------------------------------
    def critic_targets(self, batch: EpisodeBatch) -> torch.Tensor:
        """G_t^λ ``(B, T)`` from the target actors' greedy one-hot actions and the target critic."""
        with torch.no_grad():
            next_logits = self.target_mac.logits_sequence(batch)[:, 1:]  # π'(τ_{t+1}): (B, T, N, A)
            next_u = greedy_one_hot(next_logits, batch.avail_actions[:, 1:])
            next_q = each_live_step(self.target_critic, batch.live_steps(), batch.state[:, 1:],
                                    next_u.flatten(-2)).squeeze(-1)  # V_{t+1}: (B, T)
            return td_lambda_target(batch.reward, batch.terminated, batch.filled, next_q,
                                    self.cfg.gamma, self.cfg.td_lambda)

    def critic_loss(self, batch: EpisodeBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """eq. 44 with TD(λ) targets: the loss, Q(s_t, u_t) ``(B, T)`` and G_t^λ ``(B, T)``."""
        y = self.critic_targets(batch)
        u = F.one_hot(batch.actions, self.n_actions).float()  # (B, T, N, A)
        q_taken = each_live_step(self.critic, batch.live_steps(), batch.state[:, :-1], u.flatten(-2)).squeeze(-1)
        return masked_mse(q_taken, y, batch.filled), q_taken, y

    def actor_loss(self, batch: EpisodeBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """−eq. 45 averaged over filled steps and agents; and the actors' logits ``(B, T, N, A)``."""
        B, T, N, A = *batch.actions.shape, self.n_actions
        logits = self.mac.logits_sequence(batch)[:, :-1]  # π_a(τ_a,t): (B, T, N, A)
        pi = gumbel_softmax(logits, self.cfg.gumbel_temperature, self.generator, batch.avail_actions[:, :-1])
        u = F.one_hot(batch.actions, A).to(pi.dtype)
        joint = own_action_joint(u.flatten(0, 1), pi.flatten(0, 1)).view(B, T, N, N * A)  # row a: u_a = ũ_a
        state = batch.state[:, :-1].unsqueeze(2).expand(-1, -1, N, -1)
        q = each_live_step(self.critic, batch.live_steps(), state, joint).squeeze(-1)  # Q(s, u_{-a}, ũ_a): (B, T, N)
        mask = batch.filled.unsqueeze(-1).expand_as(q)
        loss = -(q * mask).sum() / mask.sum().clamp(min=1.0)
        if self.cfg.actor_logit_reg:  # λ·E[logits²] (the MADDPG reference code's regulariser)
            loss = loss + self.cfg.actor_logit_reg * masked_mse(logits, torch.zeros_like(logits), mask.unsqueeze(-1)) / A
        return loss, logits.detach()

    # --- one update ------------------------------------------------------------------------------
    def train(self, batch: EpisodeBatch, t_env: int) -> dict[str, float]:
        """One critic step (eq. 44), one actor step (eq. 45) on the updated critic, then the targets."""
        critic_loss, q_taken, y = self.critic_loss(batch)
        critic_norm = grad_step(self.critic_optimiser, self.critic_params, critic_loss, self.cfg.grad_norm_clip)
        for p in self.critic_params:  # the actor loss's gradient goes to the actors only
            p.requires_grad_(False)
        try:
            actor_loss, logits = self.actor_loss(batch)
            actor_norm = grad_step(self.actor_optimiser, self.actor_params, actor_loss, self.cfg.grad_norm_clip)
        finally:
            for p in self.critic_params:
                p.requires_grad_(True)
        self.n_updates += 1
        self.update_targets(self.n_updates, [(self.target_mac, self.mac), (self.target_critic, self.critic)])
        mask = batch.filled
        n = mask.sum().clamp(min=1.0)
        spread = (logits.max(-1).values - logits.min(-1).values).mean(-1)  # (B, T): how sure the actors are
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(),
                "critic_grad_norm": critic_norm, "actor_grad_norm": actor_norm,
                "q_taken_mean": float((q_taken.detach() * mask).sum() / n), "target_mean": float((y * mask).sum() / n),
                "logit_spread": float((spread * mask).sum() / n)}

    # --- checkpoints -----------------------------------------------------------------------------
    def checkpointed(self) -> dict[str, Any]:
        return {"mac": self.mac, "target_mac": self.target_mac, "critic": self.critic,
                "target_critic": self.target_critic, "actor_optimiser": self.actor_optimiser,
                "critic_optimiser": self.critic_optimiser}
