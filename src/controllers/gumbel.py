"""Controller for discrete MADDPG: recurrent actors output logits; exploration by Gumbel noise or ε.

The network, its inputs (obs [+ last action] [+ agent id]), the agent groups and the ε schedule
are the Q-learner's (``DiscreteController``); only what the outputs mean and how an action is
picked from them differ:

* ``exploration: gumbel``  -> u_a = argmax(logits + g), g ~ Gumbel(0, 1): a sample of softmax(logits);
* ``exploration: epsilon`` -> ε-greedy on the logits, ε linear from ``epsilon_start`` to
  ``epsilon_finish`` over ``epsilon_anneal_time`` env steps (thesis §7.1.4);
* test episodes: ε-greedy with ε = ``test_epsilon`` (0: greedy), in both modes.
"""
from __future__ import annotations

from typing import Any

import torch

from ..components.action_selectors import epsilon_greedy
from ..components.episode_buffer import EpisodeBatch
from ..components.gumbel import mask_unavailable, sample_gumbel
from ..envs.base import EnvInfo
from ..registry import controllers
from .discrete import DiscreteController

EXPLORATION_MODES = ("gumbel", "epsilon")


@controllers.register("gumbel")
class GumbelController(DiscreteController):
    """All agents' actors in one batched GRU network (``agent_groups`` sharing); outputs logits."""

    output = "agent_logits"  # contracts.Controller
    # key_readers: the config keys it reads
    reads_keys = frozenset({"exploration", "test_epsilon"})

    def __init__(self, info: EnvInfo, cfg: Any) -> None:
        super().__init__(info, cfg)
        if cfg.exploration not in EXPLORATION_MODES:
            raise ValueError(f"exploration: must be one of {EXPLORATION_MODES}, got {cfg.exploration!r}")
        self.mode = str(cfg.exploration)
        self.test_epsilon = float(cfg.test_epsilon)

    def epsilon_at(self, t_env: int, test_mode: bool) -> float:
        """ε of an episode: ``test_epsilon`` in test mode, else the schedule (epsilon mode only)."""
        if test_mode:
            return self.test_epsilon
        return self.epsilon(t_env) if self.mode == "epsilon" else 0.0

    @torch.no_grad()
    def select_actions(self, obs: torch.Tensor, avail: torch.Tensor, t_env: int, test_mode: bool) -> torch.Tensor:
        """One environment step for ``B`` envs: ``obs (B, N, O)`` -> actions ``(B, N)`` (on the run's device)."""
        obs, avail = obs.to(self.device), avail.to(self.device)
        logits, self.hidden = self.agent(self.build_inputs(obs, self.last_actions), self.hidden)
        if self.mode == "gumbel" and not test_mode:  # a sample of softmax(logits), Gumbel-max
            logits = mask_unavailable(logits, avail)
            actions = (logits + sample_gumbel(logits.shape, self.generator, logits.dtype, logits.device)).argmax(-1)
        else:
            actions = epsilon_greedy(logits, avail, self.epsilon_at(t_env, test_mode), self.generator)
        self.last_actions = actions
        return actions

    def exploration(self, t_env: int) -> dict[str, float]:
        return {"epsilon": self.epsilon(t_env)} if self.mode == "epsilon" else {}

    def logits_sequence(self, batch: EpisodeBatch) -> torch.Tensor:
        """Actor logits for every step 0..T of whole episodes: ``(B, T+1, N, A)``."""
        return self.q_sequence(batch)
