"""Q-learning on whole episodes for IQL (no mixer), VDN and QMIX (thesis eq. 43).

    L(φ) = E_D[(y_tot − Q_tot(τ, u, s; φ))²],   y_tot = r + γ (1 − terminated) max_u' Q_tot(τ', u', s'; φ_targ)

With ``double_q`` the max is taken at argmax_u' of the online Q_a and evaluated by the target.
Without a mixer (IQL) every agent's Q_a regresses on the shared-reward target on its own.
``standardise_rewards`` divides r by its running standard deviation (a scale, which keeps the
optimal policy); ``standardise_rewards_shift`` also subtracts its running mean, which moves an
episode's return in proportion to its length and so can change which policy is optimal.
"""
from __future__ import annotations

import copy
from typing import Any, Mapping

import torch

from ..components.episode_buffer import EpisodeBatch
from ..envs.base import EnvInfo
from ..registry import learners, mixers
from ..utils.running_stats import RunningMeanStd
from .targets import TargetUpdater, adam, grad_step, masked_mse, td_target


@learners.register("q_learner")
class QLearner:
    action_type = "discrete"
    buffer = "episode"

    @classmethod
    def check_config(cls, cfg: Mapping[str, Any]) -> None:
        """Settings the Q-learner cannot honour (called by the config check, before a run starts)."""
        if cfg.get("standardise_rewards_shift") and not cfg.get("standardise_rewards"):
            raise ValueError("standardise_rewards_shift: True needs standardise_rewards: True")

    def __init__(self, mac: Any, info: EnvInfo, cfg: Any) -> None:
        self.mac, self.cfg = mac, cfg
        self.mixer = mixers.get(cfg.mixer)(info.n_agents, info.state_shape, **dict(cfg.mixer_args or {})) if cfg.mixer else None
        self.target_mac = copy.deepcopy(mac)
        self.target_mixer = copy.deepcopy(self.mixer)
        self.params = list(mac.parameters()) + (list(self.mixer.parameters()) if self.mixer else [])
        self.optimiser = adam(self.params, cfg.lr)
        self.update_targets = TargetUpdater(cfg.target_update_mode, cfg.target_update_interval, cfg.target_tau)
        self.reward_stats = RunningMeanStd() if cfg.standardise_rewards else None
        self.reward_shift = bool(cfg.standardise_rewards and cfg.standardise_rewards_shift)
        self.n_updates = 0

    def _pairs(self) -> list:
        pairs = [(self.target_mac, self.mac)]
        return pairs + ([(self.target_mixer, self.mixer)] if self.mixer else [])

    def train(self, batch: EpisodeBatch, t_env: int) -> dict[str, float]:
        reward, mask = batch.reward, batch.filled
        if self.reward_stats is not None:
            self.reward_stats.update(reward[mask.bool()])
            reward = self.reward_stats.standardise(reward, shift=self.reward_shift)  # r / σ_r (or (r − μ_r) / σ_r)

        q = self.mac.q_sequence(batch)  # (B, T+1, N, A)
        chosen_q = q[:, :-1].gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1)  # Q_a(τ_a, u_a): (B, T, N)
        with torch.no_grad():
            next_avail = batch.avail_actions[:, 1:]
            q_next_target = self.target_mac.q_sequence(batch)[:, 1:].masked_fill(next_avail == 0, float("-inf"))
            if self.cfg.double_q:
                best = q[:, 1:].detach().masked_fill(next_avail == 0, float("-inf")).argmax(-1, keepdim=True)
                next_q = q_next_target.gather(-1, best).squeeze(-1)
            else:
                next_q = q_next_target.max(-1).values  # max_u' Q_a(τ', u'; φ_targ): (B, T, N)

        if self.mixer is not None:
            q_taken = self.mixer(chosen_q, batch.state[:, :-1]).squeeze(-1)  # Q_tot: (B, T)
            with torch.no_grad():
                next_q = self.target_mixer(next_q, batch.state[:, 1:]).squeeze(-1)
            y = td_target(reward, batch.terminated, next_q, self.cfg.gamma)  # eq. 43
        else:  # IQL: each agent on its own, shared reward
            q_taken = chosen_q
            y = td_target(reward.unsqueeze(-1), batch.terminated.unsqueeze(-1), next_q, self.cfg.gamma)
            mask = mask.unsqueeze(-1).expand_as(q_taken)

        loss = masked_mse(q_taken, y, mask)
        grad_norm = grad_step(self.optimiser, self.params, loss, self.cfg.grad_norm_clip)
        self.n_updates += 1
        self.update_targets(self.n_updates, self._pairs())
        n = mask.sum().clamp(min=1)
        return {"loss": loss.item(), "grad_norm": grad_norm,
                "q_taken_mean": float((q_taken.detach() * mask).sum() / n), "target_mean": float((y * mask).sum() / n)}

    def state_dict(self) -> dict:
        d = {"mac": self.mac.state_dict(), "target_mac": self.target_mac.state_dict(),
             "optimiser": self.optimiser.state_dict(), "n_updates": self.n_updates}
        if self.mixer is not None:
            d["mixer"], d["target_mixer"] = self.mixer.state_dict(), self.target_mixer.state_dict()
        if self.reward_stats is not None:
            d["reward_stats"] = self.reward_stats.state_dict()
        return d

    def load_state_dict(self, d: dict) -> None:
        self.mac.load_state_dict(d["mac"])
        self.target_mac.load_state_dict(d["target_mac"])
        self.optimiser.load_state_dict(d["optimiser"])
        self.n_updates = d["n_updates"]
        if self.mixer is not None:
            self.mixer.load_state_dict(d["mixer"])
            self.target_mixer.load_state_dict(d["target_mixer"])
        if self.reward_stats is not None:
            self.reward_stats.load_state_dict(d["reward_stats"])
