"""Actor/critic input features: the current observation plus the last K (observation, action) pairs."""
from __future__ import annotations

import numpy as np


def feature_dim(obs_dim: int, action_dim: int, k: int) -> int:
    return obs_dim + k * (obs_dim + action_dim)


class ObsHistory:
    """Per-env history for ``n_envs`` envs; zeros before the episode start."""

    def __init__(self, n_envs: int, n_agents: int, obs_dim: int, action_dim: int, k: int) -> None:
        self.k = k
        self.pairs = np.zeros((n_envs, n_agents, k, obs_dim + action_dim), np.float32)

    def features(self, obs: np.ndarray) -> np.ndarray:
        """``obs (n_envs, N, O)`` -> ``(n_envs, N, O + K·(O+A))``, newest pair first."""
        if self.k == 0:
            return obs.copy()
        return np.concatenate([obs, self.pairs.reshape(*self.pairs.shape[:2], -1)], axis=-1)

    def push(self, obs: np.ndarray, actions: np.ndarray, envs: np.ndarray | slice = slice(None)) -> None:
        if self.k == 0:
            return
        self.pairs[envs, :, 1:] = self.pairs[envs, :, :-1].copy()
        self.pairs[envs, :, 0] = np.concatenate([obs, actions], axis=-1)

    def reset(self, envs: np.ndarray | slice = slice(None)) -> None:
        self.pairs[envs] = 0
