"""Controller of DQN on the single-agent view: a feed-forward Q network over every joint action,
ε-greedy, and the check that the network's joint-action output fits in memory."""
from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn

from ..envs.base import EnvInfo
from ..modules.agents.mlp_q import mlp_q_floats
from ..registry import agents, controllers
from ..utils.device import device_of, draw
from ..utils.memory import human_bytes, machine_memory
from ..utils.schedules import LinearSchedule


def joint_q_bytes(n_joint: int, input_dim: int, hidden_dim: int, batch_size: int, n_test: int) -> int:
    """Float32 bytes DQN needs for ``n_joint`` outputs: the online and target networks, the
    gradient and Adam's two moments (5 copies of the parameters), and one update's Q tables:
    Q(s, ·) and its gradient, online and target Q(s', ·) (4 × batch) plus the test envs' rows."""
    params = mlp_q_floats(input_dim, n_joint, hidden_dim)
    return 4 * (5 * params + (4 * batch_size + n_test) * n_joint)


def run_memory(cfg: Any) -> tuple[int, str]:
    """(bytes, where) of the memory the run's networks live in: the GPU's with ``device`` on a
    GPU, else this machine's."""
    device = device_of(cfg)
    if device.type == "cuda":
        return torch.cuda.get_device_properties(device).total_memory, f"GPU {device}"
    return machine_memory(), "this machine"


def check_joint_fits(n_joint: int, input_dim: int, cfg: Any, what: str = "", limit: int | None = None) -> None:
    """Raise a one-line ``ValueError`` when DQN's joint-action network would not fit in memory
    (``limit`` bytes; by default the memory of the run's device, ``run_memory``); ``what`` says
    where ``n_joint`` comes from."""
    hidden, batch, n_test = int(cfg["hidden_dim"]), int(cfg["batch_size"]), int(cfg["test_nepisode"])
    have, where = (limit, "this machine") if limit else run_memory(cfg)
    need = joint_q_bytes(n_joint, input_dim, hidden, batch, n_test)
    if need > have:
        raise ValueError(f"DQN: {what or ''}{n_joint:,} joint actions, the Q network (hidden_dim {hidden}, "
                         f"batch_size {batch}) would need about {human_bytes(need)} of memory, {where} has "
                         f"{human_bytes(have)}: use fewer agents or actions per agent")


@controllers.register("dqn")
class DQNController(nn.Module):
    """One agent: its observation (the global state) -> Q(s, ·) over ``info.n_actions`` joint actions."""

    action_type, output = "discrete", "joint_q"  # contracts.Controller
    # key_readers: the config keys it reads
    reads_keys = frozenset({"agent", "hidden_dim", "epsilon_start", "epsilon_finish", "epsilon_anneal_time"})

    def __init__(self, info: EnvInfo, cfg: Any) -> None:
        super().__init__()
        if info.n_agents != 1 or not info.discrete:
            raise ValueError(f"mac: dqn needs one agent with discrete actions (single_agent_view: True), "
                             f"got {info.n_agents} agents with {info.action_type} actions")
        self.n_actions, self.input_dim = info.n_actions, info.obs_shape  # input_dim: what the buffer stores
        check_joint_fits(self.n_actions, self.input_dim, cfg)
        self.agent = agents.get(cfg.agent)(self.input_dim, self.n_actions, None, hidden_dim=int(cfg.hidden_dim))
        self.epsilon = LinearSchedule(cfg.epsilon_start, cfg.epsilon_finish, cfg.epsilon_anneal_time)
        self.generator = torch.Generator().manual_seed(int(cfg.seed))
        self.device = device_of(cfg)
        self.to(self.device)  # built on the CPU first: the same initial weights on every device

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs (..., O)`` -> ``Q (..., n_actions)``."""
        return self.agent(obs)

    def init_hidden(self, batch_size: int) -> None:
        """Feed-forward: nothing to reset between episodes."""

    @torch.no_grad()
    def select_actions(self, obs: torch.Tensor, avail: torch.Tensor | None, t_env: int,
                       test_mode: bool) -> torch.Tensor:
        """``obs (B, 1, O)`` -> joint action indices ``(B, 1)``: a uniform random joint action with
        probability ε, else argmax_u Q(s, u) (every joint action is available in the single-agent view)."""
        greedy = self.agent(obs.to(self.device)).argmax(-1)
        eps = 0.0 if test_mode else self.epsilon(t_env)
        if eps <= 0:
            return greedy
        random = draw(torch.randint, 0, self.n_actions, greedy.shape, generator=self.generator, device=self.device)
        explore = draw(torch.rand, greedy.shape, generator=self.generator, device=self.device) < eps
        return torch.where(explore, random, greedy)

    def exploration(self, t_env: int) -> dict[str, float]:
        return {"epsilon": self.epsilon(t_env)}
