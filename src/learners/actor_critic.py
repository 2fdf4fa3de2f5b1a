"""What FACMAC, JAD3, continuous IQL and TD3 share: actors, per-agent critics, mixers, targets.

``n_approx`` complete critic+mixer approximations are kept (JAD3/TD3: 2). The critic computes
every approximation of every Q_a in one batched forward, ``(B, n_approx, N)``, and the mixer
mixes every approximation with its own weights in one batched forward, ``(B, n_approx)``.

A learner defines two losses, each a pure function of tensors: ``critic_loss(batch, ...)`` ->
(loss, Q taken) and ``actor_objective(batch)`` -> (J, pre-tanh z); ``train()`` takes a gradient
step on each and updates the targets. How the steps are made fast (one flat buffer per network
group, ``torch.compile`` with ``compile: true``) is in ``fast/``, below the maths.
"""
from __future__ import annotations

import copy
from typing import Any

import torch
import torch.nn as nn

from ..components.transition_buffer import TransitionBatch
from ..controllers.continuous import add_agent_id
from ..envs.base import EnvInfo
from ..modules.grouping import AgentGroups
from ..registry import critics, mixers
from ..utils.device import device_of
from .fast import FlatParameters, compiled
from .targets import adam

# |tanh z| > 0.999 (tanh'(z) < 0.002): an action this close to the Box edge barely moves under
# the actor's gradient; at |z| > 9 tanh(z) rounds to ±1 in float32 and the gradient is exactly 0
SATURATED_Z = float(torch.atanh(torch.tensor(0.999)))


def adam_epsilon(cfg: Any, network: str) -> float:
    """Adam's ε of the ``actor`` or ``critic`` optimiser: ``<network>_optimizer_epsilon``, or
    ``optimizer_epsilon`` when that is null (the thesis's code has one ε for both)."""
    own = cfg.get(f"{network}_optimizer_epsilon")
    return float(cfg.optimizer_epsilon if own is None else own)


def saturated_fraction(z: torch.Tensor) -> float:
    """Fraction of action entries whose pre-tanh output is in tanh's flat zone."""
    return (z.detach().abs() > SATURATED_Z).float().mean().item()


class ActorCriticLearner:
    # contracts.Learner: what it needs from the env, controller, buffer and mixer
    action_type, buffer, controller_output = "continuous", "transition", "actions"
    needs_mixer, single_agent = "optional", None
    # key_readers: the config keys it reads
    reads_keys = frozenset({"actions_regularization", "actor_grad_norm_clip", "actor_lr", "actor_optimizer_epsilon",
        "actor_preact_reg", "compile", "critic", "critic_grad_norm_clip", "critic_groups", "critic_hidden_dim",
        "critic_lr", "critic_optimizer_epsilon", "gamma", "mixer", "obs_agent_id", "optimizer_epsilon",
        "target_tau"})
    n_approx = 1
    # weights that fit another number of agents (utils/transfer.py); the mixer is sized by the count
    transferable = {"mac": "actor_groups", "target_mac": "actor_groups",
                    "critic": "critic_groups", "target_critic": "critic_groups"}

    def __init__(self, mac: Any, info: EnvInfo, cfg: Any) -> None:
        self.mac, self.cfg, self.info = mac, cfg, info
        self.target_mac = copy.deepcopy(mac)
        self.critic, self.mixer = self.build_critic(mac, info, cfg)
        self.device = device_of(cfg)  # the mac is already there; built on the CPU, the same initial weights
        for module in (self.critic, self.mixer):
            if module is not None:
                module.to(self.device)
        self.target_critic = copy.deepcopy(self.critic)
        self.target_mixer = copy.deepcopy(self.mixer)
        self.actor_weights = FlatParameters([mac])
        self.critic_weights = FlatParameters([self.critic, self.mixer])
        self.target_actor_weights = FlatParameters([self.target_mac], grads=False)
        self.target_critic_weights = FlatParameters([self.target_critic, self.target_mixer], grads=False)
        self.actor_params, self.critic_params = self.actor_weights.leaves, self.critic_weights.leaves
        self.actor_optimiser = adam([self.actor_weights.flat], cfg.actor_lr, adam_epsilon(cfg, "actor"), fused=True)
        self.critic_optimiser = adam([self.critic_weights.flat], cfg.critic_lr, adam_epsilon(cfg, "critic"), fused=True)
        self.n_updates = 0
        if cfg.compile:
            self.critic_loss = compiled(self.critic_loss)
            self.policy_loss = compiled(self.policy_loss)

    def build_critic(self, mac: Any, info: EnvInfo, cfg: Any) -> tuple[nn.Module, nn.Module | None]:
        """Per-agent critics Q_a(o_a[, id], u_a) (``n_approx`` copies) and the mixer, if any."""
        n = info.n_agents
        critic_in = mac.input_dim + n * bool(cfg.obs_agent_id)
        groups = AgentGroups(cfg.critic_groups, n, "critic_groups")
        critic = critics.get(cfg.critic)(critic_in, info.n_actions, groups, hidden_dim=cfg.critic_hidden_dim,
                                         copies=self.n_approx)
        mixer = None
        if cfg.mixer:
            mixer = mixers.get(cfg.mixer)(n, info.state_shape, copies=self.n_approx, **dict(cfg.mixer_args or {}))
        return critic, mixer

    # --- building blocks -----------------------------------------------------------------
    def q_agents(self, critic: nn.Module, obs: torch.Tensor, actions: torch.Tensor,
                 copies: int | None = None) -> torch.Tensor:
        """Q_a(o_a, u_a) of every approximation, ``(B, n_approx, N)``, or of the first ``copies``."""
        obs = add_agent_id(obs, self.info.n_agents) if self.cfg.obs_agent_id else obs
        return critic(obs, actions) if copies is None else critic(obs, actions, copies=copies)

    def mix(self, mixer: nn.Module | None, q_agents: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """Q_tot of every approximation ``(B, n_approx)``; without a mixer the Q_a stay ``(B, n_approx, N)``."""
        if mixer is None:
            return q_agents
        return mixer(q_agents if self.n_approx > 1 else q_agents[:, 0], state)

    def bootstrap(self, batch: TransitionBatch, next_q: torch.Tensor) -> torch.Tensor:
        """r + γ (1 − terminated) · next_q, broadcast over the trailing axes of ``next_q``."""
        shape = (-1,) + (1,) * (next_q.dim() - 1)
        return batch.reward.view(shape) + self.cfg.gamma * (1 - batch.terminated.view(shape)) * next_q

    def actor_loss(self, objective: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """−E[J] + λ·E[z²] + μ·E[a²], λ = ``actor_preact_reg``, μ = ``actions_regularization``
        (both 0: the thesis's plain objective). The penalty on the pre-tanh output z, as in the
        MADDPG reference code's action regulariser, keeps z out of tanh's flat zone, where the
        actor's gradient vanishes; the one on the actions a = squash(z) is the thesis's code's
        (μ = 1e-3 where its ``actions_regularization`` is on), the mean over batch, agents and
        action dimensions."""
        loss = -objective.mean()
        if self.cfg.actor_preact_reg:
            loss = loss + self.cfg.actor_preact_reg * z.pow(2).mean()
        if self.cfg.actions_regularization:
            loss = loss + self.cfg.actions_regularization * self.mac.actor.squash(z).pow(2).mean()
        return loss

    # --- the two losses a learner defines (``compile: true`` compiles them) ----------------------
    def critic_loss(self, batch: TransitionBatch, *noise: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The critic (+mixer) loss and the Q values of the batch's actions (detached)."""
        raise NotImplementedError(f"{type(self).__name__} must define critic_loss")

    def actor_objective(self, batch: TransitionBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """The objective J the actors maximise, per sample (or per sample and agent), and z."""
        raise NotImplementedError(f"{type(self).__name__} must define actor_objective")

    def policy_loss(self, batch: TransitionBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """The actor loss of the learner's ``actor_objective`` and its pre-tanh z."""
        objective, z = self.actor_objective(batch)
        return self.actor_loss(objective, z), z

    def train(self, batch: TransitionBatch, t_env: int) -> dict[str, float]:
        """One update (FACMAC eq. 46–47, MADDPG eq. 44–45, continuous IQL): a critic step, an
        actor step through the updated critic, then the Polyak update of every target."""
        critic_loss, q = self.critic_loss(batch)  # eq. 46 (MADDPG: eq. 44)
        critic_norm = self.critic_weights.grad_step(self.critic_optimiser, critic_loss, self.cfg.critic_grad_norm_clip)
        actor_loss, z = self.policy_loss(batch)  # eq. 47 (MADDPG: eq. 45)
        actor_norm = self.actor_weights.grad_step(self.actor_optimiser, actor_loss, self.cfg.actor_grad_norm_clip,
                                                  only_these=True)  # no critic or mixer gradient changes
        self.update_targets()
        self.n_updates += 1
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "q_taken_mean": q.mean().item(),
                "critic_grad_norm": critic_norm, "actor_grad_norm": actor_norm,
                "actor_saturated": saturated_fraction(z)}

    def update_targets(self) -> None:
        """Polyak: target ← (1 − τ)·target + τ·online, for actors, critics and mixers."""
        self.target_actor_weights.lerp_towards(self.actor_weights, self.cfg.target_tau)
        self.target_critic_weights.lerp_towards(self.critic_weights, self.cfg.target_tau)

    # --- checkpoints -------------------------------------------------------------------------
    def _modules(self) -> dict[str, Any]:
        mods = {"mac": self.mac, "target_mac": self.target_mac, "critic": self.critic,
                "target_critic": self.target_critic, "actor_optimiser": self.actor_optimiser,
                "critic_optimiser": self.critic_optimiser}
        if self.mixer is not None:
            mods.update(mixer=self.mixer, target_mixer=self.target_mixer)
        return mods

    def state_dict(self) -> dict:
        return {**{k: m.state_dict() for k, m in self._modules().items()}, "n_updates": self.n_updates}

    def load_state_dict(self, d: dict) -> None:
        flat_layout = {"actor_optimiser": self.actor_weights, "critic_optimiser": self.critic_weights}
        for k, m in self._modules().items():
            m.load_state_dict(flat_layout[k].optimiser_state(d[k]) if k in flat_layout else d[k])
        self.n_updates = d["n_updates"]
