"""Preallocated replay of single transitions for feed-forward actor-critic methods.

Stores (o, s, u, r, terminated, o', s'); a time-limit cut is stored as not terminated, so the
target bootstraps from o', s'. Observations are the actor/critic input features (with the
last K observation-action pairs when ``obs_history`` is used). Each transition also keeps its
discounted return-to-go G = Σ_k γ^k r_{t+k} to the end of its episode (where the episode ended
or was cut), NaN where it is not known (a chunk or checkpoint without it).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from ..envs.base import EnvInfo
from ..registry import buffers
from ..utils.device import host_to_device
from .ring import load_ring, ring_state


@dataclass
class TransitionBatch:
    obs: torch.Tensor  # (B, N, F)
    state: torch.Tensor  # (B, S)
    actions: torch.Tensor  # (B, N, A)
    reward: torch.Tensor  # (B,)
    terminated: torch.Tensor  # (B,)
    next_obs: torch.Tensor  # (B, N, F)
    next_state: torch.Tensor  # (B, S)
    return_to_go: torch.Tensor | None = None  # (B,)


@dataclass
class TransitionChunk:
    """Transitions collected in one round (numpy), for ``TransitionBuffer.insert``."""

    obs: np.ndarray
    state: np.ndarray
    actions: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    next_obs: np.ndarray
    next_state: np.ndarray
    return_to_go: np.ndarray | None = None  # (n,) discounted return from each step to its episode's end

    @property
    def n_samples(self) -> int:
        return int(self.reward.shape[0])


def _field(chunk: TransitionChunk, name: str) -> np.ndarray:
    """``chunk.name``; a chunk without returns-to-go stores NaN (unknown) for them."""
    value = getattr(chunk, name)
    return np.full(chunk.n_samples, np.nan, np.float32) if value is None else value


@buffers.register("transition")
class TransitionBuffer:
    """Ring buffer of ``capacity`` transitions on ``device``, sampled uniformly with replacement
    (the sampling generator stays on the CPU)."""

    stores = "transition"  # contracts.Buffer: what the parallel runner collects

    def __init__(self, info: EnvInfo, capacity: int, seed: int = 0, obs_dim: int | None = None,
                 device: torch.device | str = "cpu") -> None:
        F, N, A = obs_dim or info.obs_shape, info.n_agents, info.n_actions
        self.capacity, self.device = capacity, torch.device(device)
        on = {"device": self.device}
        self.obs = torch.zeros(capacity, N, F, **on)
        self.next_obs = torch.zeros(capacity, N, F, **on)
        self.state = torch.zeros(capacity, info.state_shape, **on)
        self.next_state = torch.zeros(capacity, info.state_shape, **on)
        self.actions = torch.zeros(capacity, N, A, **on)
        self.reward = torch.zeros(capacity, **on)
        self.terminated = torch.zeros(capacity, **on)
        self.return_to_go = torch.zeros(capacity, **on)
        self.index, self.size = 0, 0
        self.generator = torch.Generator().manual_seed(seed)

    def slots(self, n: int) -> torch.Tensor:
        """The ring positions of the next ``n`` inserted transitions, on the buffer's device."""
        return (self.index + torch.arange(n, device=self.device)) % self.capacity

    def insert(self, chunk: TransitionChunk) -> None:
        n = chunk.n_samples
        idx = self.slots(n)
        for name in self.FIELDS:
            getattr(self, name)[idx] = host_to_device(_field(chunk, name), self.device, torch.float32)
        self.index = (self.index + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def can_sample(self, batch_size: int) -> bool:
        return self.size >= batch_size

    FIELDS = ("obs", "next_obs", "state", "next_state", "actions", "reward", "terminated", "return_to_go")

    def state_dict(self) -> dict:
        """The stored transitions (only the filled slots) and the ring position."""
        return ring_state(self, self.FIELDS)

    def load_state_dict(self, d: dict) -> None:
        """Restore ``state_dict()``; one saved without returns-to-go leaves them NaN (unknown)."""
        if "return_to_go" not in d:
            d = {**d, "return_to_go": torch.full((int(d["size"]),), float("nan"), device="cpu")}
        load_ring(self, d, self.FIELDS)

    def sample(self, batch_size: int) -> TransitionBatch:
        idx = torch.randint(0, self.size, (batch_size,), generator=self.generator, device="cpu").to(self.device)
        return TransitionBatch(self.obs[idx], self.state[idx], self.actions[idx], self.reward[idx],
                               self.terminated[idx], self.next_obs[idx], self.next_state[idx],
                               self.return_to_go[idx])


@buffers.register("transition_discrete")
class DiscreteTransitionBuffer(TransitionBuffer):
    """``TransitionBuffer`` for discrete actions: one action index per agent, ``actions (B, N)``
    long, so that a large action space (DQN's joint actions) costs one integer per transition."""

    def __init__(self, info: EnvInfo, capacity: int, seed: int = 0, obs_dim: int | None = None,
                 device: torch.device | str = "cpu") -> None:
        super().__init__(replace(info, n_actions=1), capacity, seed=seed, obs_dim=obs_dim, device=device)
        self.actions = torch.zeros(capacity, info.n_agents, dtype=torch.long, device=self.device)

    def insert(self, chunk: TransitionChunk) -> None:
        n = chunk.n_samples
        idx = self.slots(n)
        for name in self.FIELDS:
            dest = getattr(self, name)
            dest[idx] = host_to_device(_field(chunk, name), self.device, dest.dtype).reshape(n, *dest.shape[1:])
        self.index = (self.index + n) % self.capacity
        self.size = min(self.size + n, self.capacity)
