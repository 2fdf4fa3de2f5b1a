"""Any multi-agent adapter seen as one agent, for the single-agent baselines (TD3, DQN).

The agent observes the global state and outputs the whole action: the concatenation of every
sub-action (continuous), or one choice among n_actions ** n_agents joint actions (discrete).
Reward, episodes and test seeds are the wrapped env's.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .base import EnvInfo, MultiAgentEnv


class SingleAgentView(MultiAgentEnv):
    def __init__(self, env: MultiAgentEnv) -> None:
        self.env = env
        self.inner = env.get_env_info()
        i = self.inner
        if i.discrete:
            self._radix = i.n_actions ** np.arange(i.n_agents - 1, -1, -1)
            self.info = EnvInfo(1, i.state_shape, i.state_shape, i.episode_limit, "discrete", i.n_actions ** i.n_agents)
        else:
            self.info = EnvInfo(1, i.state_shape, i.state_shape, i.episode_limit, "continuous",
                                i.n_actions * i.n_agents, tuple(i.action_low) * i.n_agents,
                                tuple(i.action_high) * i.n_agents)

    def joint_to_actions(self, actions: Sequence | np.ndarray) -> np.ndarray:
        """The single agent's action -> per-agent actions for the wrapped env."""
        i, a = self.inner, np.asarray(actions)
        if i.discrete:
            return (int(a.reshape(-1)[0]) // self._radix) % i.n_actions
        return a.reshape(i.n_agents, i.n_actions)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        _, state = self.env.reset(seed=seed)
        return state[None].copy(), state

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]:
        return self.env.step(self.joint_to_actions(actions))

    def get_obs(self) -> np.ndarray:
        return self.env.get_state()[None].copy()

    def get_state(self) -> np.ndarray:
        return self.env.get_state()

    def get_avail_actions(self) -> np.ndarray:
        return np.ones((1, self.info.n_actions), np.float32)

    def get_env_info(self) -> EnvInfo:
        return self.info

    def render(self) -> np.ndarray:
        return self.env.render()

    def close(self) -> None:
        self.env.close()
