"""Any multi-agent adapter seen as one agent, for the single-agent baselines (TD3, DQN).

The agent observes the global state and outputs the whole action: the concatenation of every
sub-action (continuous), or one choice among n_actions ** n_agents joint actions (discrete).
Reward, episodes and test seeds are the wrapped env's.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .base import EnvInfo, MultiAgentEnv

#: the largest joint index an int64 holds (with a margin): more joint actions cannot be indexed
MAX_JOINT_ACTIONS = 2 ** 62


def joint_size(n_actions: int, n_agents: int) -> int:
    """n_actions ** n_agents, the number of discrete joint actions (a Python int: never overflows)."""
    return int(n_actions) ** int(n_agents)


def _radix(n_actions: int, n_agents: int) -> np.ndarray:
    return int(n_actions) ** np.arange(int(n_agents) - 1, -1, -1, dtype=np.int64)


def joint_index(actions: Sequence | np.ndarray, n_actions: int) -> np.ndarray:
    """Per-agent actions ``(..., N)`` -> joint indices ``(...)`` in base ``n_actions``, agent 0 the
    most significant digit (with 2 actions: the actions read as a binary number, as in the thesis)."""
    a = np.asarray(actions, dtype=np.int64)
    return (a * _radix(n_actions, a.shape[-1])).sum(-1)


def split_joint(index: int | Sequence | np.ndarray, n_actions: int, n_agents: int) -> np.ndarray:
    """Joint indices ``(...)`` -> per-agent actions ``(..., N)``: the inverse of ``joint_index``."""
    idx = np.asarray(index, dtype=np.int64)[..., None]
    return (idx // _radix(n_actions, n_agents)) % int(n_actions)


class SingleAgentView(MultiAgentEnv):
    def __init__(self, env: MultiAgentEnv) -> None:
        self.env = env
        self.inner = env.get_env_info()
        i = self.inner
        if i.discrete:
            n_joint = joint_size(i.n_actions, i.n_agents)
            if n_joint > MAX_JOINT_ACTIONS:
                raise ValueError(f"single_agent_view: {i.n_actions}^{i.n_agents} = {n_joint:.3e} joint actions "
                                 f"do not fit a 64-bit index")
            self._radix = _radix(i.n_actions, i.n_agents)
            self.info = EnvInfo(1, i.state_shape, i.state_shape, i.episode_limit, "discrete", i.n_actions ** i.n_agents)
        else:
            self.info = EnvInfo(1, i.state_shape, i.state_shape, i.episode_limit, "continuous",
                                i.n_actions * i.n_agents, tuple(i.action_low) * i.n_agents,
                                tuple(i.action_high) * i.n_agents)

    def joint_to_actions(self, actions: Sequence | np.ndarray) -> np.ndarray:
        """The single agent's action -> per-agent actions for the wrapped env."""
        i, a = self.inner, np.asarray(actions)
        if i.discrete:
            return split_joint(int(a.reshape(-1)[0]), i.n_actions, i.n_agents)
        split = getattr(self.env, "split_single_action", None)
        if split is not None:  # an env whose single-agent action has its own order (ant_direction)
            return split(a)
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

    def rng_state(self) -> Any:
        """The wrapped env's generator state (the view draws nothing itself), for exact resumes."""
        return self.env.rng_state()

    def set_rng_state(self, state: Any) -> None:
        self.env.set_rng_state(state)

    def close(self) -> None:
        self.env.close()
