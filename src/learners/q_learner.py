"""Q-learning on whole episodes for IQL (no mixer), VDN and QMIX (thesis eq. 43).

    L(φ) = E_D[(y_tot − Q_tot(τ, u, s; φ))²],   y_tot = r + γ (1 − terminated) max_u' Q_tot(τ', u', s'; φ_targ)

With ``double_q`` the max is taken at argmax_u' of the online Q_a and evaluated by the target.
``td_lambda`` > 0 replaces the one-step y by TD(λ) returns over whole episodes (``td_lambda_target``,
TransfQMIX §5.4), bootstrapped from the same target values; 0 keeps the one-step target exactly.
``target_unroll_from: 1`` starts the target network's recurrence at step 1 from a zero hidden
state, as the thesis's QMIX code does (its target Q at step t + 1 never saw step 0); 0 unrolls
the target from step 0, as the online network.
A mixer with ``takes_agent_hidden`` (the transformer mixer) also gets the agents' hidden states,
detached as in the TransfQMIX code; a ``recurrent`` mixer's target runs from s_0, as the online one.
Without a mixer (IQL) every agent's Q_a regresses on the shared-reward target on its own.
Agents and mixers compute only the steps each episode has (the batch's lengths: observations
0..L of an episode of L steps for the agents, its L steps for the mixers); the loss masks the
padding as before, so the values are those of the padded computation, to float rounding.
``standardise_rewards`` divides r by its running standard deviation (a scale, which keeps the
optimal policy); ``standardise_rewards_shift`` also subtracts its running mean, which moves an
episode's return in proportion to its length and so can change which policy is optimal.
"""
from __future__ import annotations

import copy
from typing import Any, Mapping

import torch

from ..components.episode_buffer import EpisodeBatch
from ..components.live_steps import LiveSteps, each_live_step
from ..envs.base import EnvInfo
from ..registry import learners, mixers
from ..utils.device import device_of
from ..utils.running_stats import RunningMeanStd
from .discrete_base import DiscreteLearner
from .targets import TargetUpdater, adam, grad_step, masked_mse, td_lambda_target, td_target


@learners.register("q_learner")
class QLearner(DiscreteLearner):
    # contracts.Learner: recurrent agents' Q-values on whole episodes, mixed (QMIX, VDN) or not (IQL)
    buffer, controller_output, needs_mixer = "episode", "agent_q", "optional"
    # key_readers: the config keys it reads
    reads_keys = frozenset({"mixer", "double_q", "standardise_rewards", "standardise_rewards_shift",
        "target_unroll_from", "td_lambda"})
    # weights that fit another number of agents (utils/transfer.py); the mixer is sized by the count
    transferable = {"mac": "agent_groups", "target_mac": "agent_groups"}

    @classmethod
    def check_config(cls, cfg: Mapping[str, Any]) -> None:
        """Settings the Q-learner cannot honour (called by the config check, before a run starts)."""
        if cfg.get("standardise_rewards_shift") and not cfg.get("standardise_rewards"):
            raise ValueError("standardise_rewards_shift: True needs standardise_rewards: True")
        if int(cfg.get("target_unroll_from", 0)) and cfg.get("mixer") and getattr(
                mixers.get(cfg["mixer"]), "takes_agent_hidden", False):
            raise ValueError(f"target_unroll_from: 1 is for mixers of Q-values alone; mixer "
                             f"'{cfg['mixer']}' reads the agents' hidden states from step 0 (set 0)")

    def __init__(self, mac: Any, info: EnvInfo, cfg: Any) -> None:
        self.mac, self.cfg = mac, cfg
        self.mixer = _build_mixer(info, cfg).to(device_of(cfg)) if cfg.mixer else None  # the mac is already there
        self.mixer_hidden = bool(getattr(self.mixer, "takes_agent_hidden", False))
        self.td_lambda = float(cfg.get("td_lambda", 0.0) or 0.0)
        self.target_start = int(cfg.get("target_unroll_from", 0))  # 1: the thesis's QMIX code
        self.target_mac = copy.deepcopy(mac)
        self.target_mixer = copy.deepcopy(self.mixer)
        self.params = list(mac.parameters()) + (list(self.mixer.parameters()) if self.mixer else [])
        self.optimiser = adam(self.params, cfg.lr, cfg.optimizer_epsilon)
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

        q, hid = self._q(self.mac, batch)  # (B, T+1, N, A)
        chosen_q = q[:, :-1].gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1)  # Q_a(τ_a, u_a): (B, T, N)
        with torch.no_grad():
            next_avail = batch.avail_actions[:, 1:]
            q_target, target_hid = self._q(self.target_mac, batch, start=self.target_start)
            q_next_target = q_target[:, 1:].masked_fill(next_avail == 0, float("-inf"))
            if self.cfg.double_q:
                best = q[:, 1:].detach().masked_fill(next_avail == 0, float("-inf")).argmax(-1, keepdim=True)
                next_q = q_next_target.gather(-1, best).squeeze(-1)
            else:
                next_q = q_next_target.max(-1).values  # max_u' Q_a(τ', u'; φ_targ): (B, T, N)

        if self.mixer is not None:
            extra = (hid[:, :-1].detach(),) if self.mixer_hidden else ()
            q_taken = _mix(self.mixer, batch.live_steps(), chosen_q, batch.state[:, :-1], *extra).squeeze(-1)  # Q_tot: (B, T)
            with torch.no_grad():
                next_q = self._target_mix(next_q, batch, target_hid)
            y = self._y(reward, batch.terminated, batch.filled, next_q)  # eq. 43
        else:  # IQL: each agent on its own, shared reward
            q_taken = chosen_q
            y = self._y(reward.unsqueeze(-1), batch.terminated.unsqueeze(-1), batch.filled.unsqueeze(-1), next_q)
            mask = mask.unsqueeze(-1).expand_as(q_taken)

        loss = masked_mse(q_taken, y, mask)
        grad_norm = grad_step(self.optimiser, self.params, loss, self.cfg.grad_norm_clip)
        self.n_updates += 1
        self.update_targets(self.n_updates, self._pairs())
        n = mask.sum().clamp(min=1)
        return {"loss": loss.item(), "grad_norm": grad_norm,
                "q_taken_mean": float((q_taken.detach() * mask).sum() / n), "target_mean": float((y * mask).sum() / n)}

    def _q(self, mac: Any, batch: EpisodeBatch, start: int = 0) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Q-values ``(B, T+1, N, A)`` and, for a mixer that reads them, the agents' hidden states
        (the recurrence from step ``start``)."""
        if self.mixer_hidden:
            return mac.q_sequence(batch, hidden=True, start=start)
        return mac.q_sequence(batch, start=start), None

    def _target_mix(self, next_q: torch.Tensor, batch: EpisodeBatch, hid: torch.Tensor | None) -> torch.Tensor:
        """Target Q_tot of steps 1..T: ``(B, T)``."""
        if getattr(self.target_mixer, "recurrent", False):  # its recurrent tokens start at s_0, as online
            q_full = torch.cat([next_q[:, :1], next_q], dim=1)  # step 0's Q fills a slot; its Q_tot is dropped
            return _mix(self.target_mixer, batch.live_steps(extra=1), q_full, batch.state, hid).squeeze(-1)[:, 1:]
        extra = (hid[:, 1:],) if self.mixer_hidden else ()
        return _mix(self.target_mixer, batch.live_steps(), next_q, batch.state[:, 1:], *extra).squeeze(-1)

    def _y(self, reward: torch.Tensor, terminated: torch.Tensor, filled: torch.Tensor,
           next_q: torch.Tensor) -> torch.Tensor:
        """One-step targets (eq. 43) or, with td_lambda > 0, TD(λ) returns of whole episodes."""
        if self.td_lambda > 0:
            return td_lambda_target(reward, terminated, filled, next_q, self.cfg.gamma, self.td_lambda)
        return td_target(reward, terminated, next_q, self.cfg.gamma)

    def checkpointed(self) -> dict[str, Any]:
        return {"mac": self.mac, "target_mac": self.target_mac, "optimiser": self.optimiser,
                "mixer": self.mixer, "target_mixer": self.target_mixer, "reward_stats": self.reward_stats}


def _mix(mixer: Any, live: LiveSteps | None, qs: torch.Tensor, states: torch.Tensor, *extra: torch.Tensor) -> torch.Tensor:
    """``mixer(qs (B, T, N), states (B, T, S), *extra) -> (B, T, 1)`` on the live steps only (zeros
    elsewhere): a mixer that ``takes_live_steps`` is told them; one that mixes ``each_step_alone``
    gets the live steps' rows; any other mixer computes every step."""
    if live is not None and getattr(mixer, "takes_live_steps", False):
        return mixer(qs, states, *extra, live=live)
    if getattr(mixer, "each_step_alone", False):
        return each_live_step(mixer, live, qs, states, *extra)
    return mixer(qs, states, *extra)


def _build_mixer(info: EnvInfo, cfg: Any) -> Any:
    """The configured mixer: ``from_config(info, cfg)`` where it has one (the transformer mixer),
    else ``(n_agents, state_shape, **mixer_args)``."""
    cls = mixers.get(cfg.mixer)
    if hasattr(cls, "from_config"):
        return cls.from_config(info, cfg)
    return cls(info.n_agents, info.state_shape, **dict(cfg.mixer_args or {}))
