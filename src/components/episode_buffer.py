"""Preallocated replay of whole episodes for recurrent value-based methods.

Index t holds (o_t, s_t, u_t, r_t, terminated_t); obs/state/avail have one extra slot T for
the observation after the last step, so a time-limit cut can still bootstrap from it.
``filled[t]`` marks real steps; ``terminated[t]`` only a true terminal state (never truncation).
A sampled batch also carries each episode's length (on the CPU), so that the recurrent learners
compute only the steps each episode has (``live_steps.LiveSteps``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..envs.base import EnvInfo
from ..registry import buffers
from ..utils.device import host_to_device
from .live_steps import LiveSteps
from .ring import load_ring, ring_state


@dataclass
class EpisodeBatch:
    obs: torch.Tensor  # (B, T+1, N, O)
    state: torch.Tensor  # (B, T+1, S)
    avail_actions: torch.Tensor  # (B, T+1, N, A)
    actions: torch.Tensor  # (B, T, N) long
    reward: torch.Tensor  # (B, T)
    terminated: torch.Tensor  # (B, T) 1 only at a true terminal step
    truncated: torch.Tensor  # (B, T) 1 only at a time-limit cut
    filled: torch.Tensor  # (B, T) 1 for real steps
    lengths: torch.Tensor | None = None  # (B,) long on the CPU: filled steps per episode; None: all T

    @property
    def max_t(self) -> int:
        return self.reward.shape[1]

    def live_steps(self, extra: int = 0) -> LiveSteps | None:
        """The live steps of sequences of ``lengths + extra`` steps padded to ``T + extra``
        (``extra = 1``: the observations 0..L of an episode of L steps); None where every episode
        fills the batch or no lengths are known: then every step is computed."""
        lengths = None if self.lengths is None else self.lengths + extra
        return LiveSteps.of(lengths, self.max_t + extra, self.reward.device)


class EpisodeRecorder:
    """Numpy arrays for one episode being collected, reused between episodes."""

    def __init__(self, info: EnvInfo) -> None:
        T, N = info.episode_limit, info.n_agents
        self.obs = np.zeros((T + 1, N, info.obs_shape), np.float32)
        self.state = np.zeros((T + 1, info.state_shape), np.float32)
        self.avail = np.ones((T + 1, N, info.n_actions), np.float32)
        self.actions = np.zeros((T, N), np.int64)
        self.reward = np.zeros(T, np.float32)
        self.terminated = np.zeros(T, np.float32)
        self.truncated = np.zeros(T, np.float32)
        self.length = 0

    @property
    def n_samples(self) -> int:
        """One episode: recurrent learners do one update per finished episode."""
        return 1

    def start(self, obs: np.ndarray, state: np.ndarray, avail: np.ndarray) -> None:
        self.length = 0
        self.terminated[:] = 0
        self.truncated[:] = 0
        self.obs[0], self.state[0], self.avail[0] = obs, state, avail

    def add(self, actions: np.ndarray, reward: float, terminated: bool, truncated: bool,
            next_obs: np.ndarray, next_state: np.ndarray, next_avail: np.ndarray) -> None:
        t = self.length
        self.actions[t], self.reward[t] = actions, reward
        self.terminated[t], self.truncated[t] = float(terminated), float(truncated)
        self.obs[t + 1], self.state[t + 1], self.avail[t + 1] = next_obs, next_state, next_avail
        self.length = t + 1


@buffers.register("episode")
class EpisodeBuffer:
    """Ring buffer of ``capacity`` episodes on ``device``, sampled uniformly (the episode lengths
    and the sampling generator stay on the CPU)."""

    stores = "episode"  # contracts.Buffer: what the episode runner collects

    def __init__(self, info: EnvInfo, capacity: int, seed: int = 0, obs_dim: int | None = None,
                 device: torch.device | str = "cpu") -> None:
        T, N = info.episode_limit, info.n_agents
        self.capacity, self.device = capacity, torch.device(device)
        on = {"device": self.device}
        self.obs = torch.zeros(capacity, T + 1, N, info.obs_shape, **on)
        self.state = torch.zeros(capacity, T + 1, info.state_shape, **on)
        self.avail_actions = torch.ones(capacity, T + 1, N, info.n_actions, **on)
        self.actions = torch.zeros(capacity, T, N, dtype=torch.long, **on)
        self.reward = torch.zeros(capacity, T, **on)
        self.terminated = torch.zeros(capacity, T, **on)
        self.truncated = torch.zeros(capacity, T, **on)
        self.filled = torch.zeros(capacity, T, **on)
        self.lengths = torch.zeros(capacity, dtype=torch.long, device="cpu")
        self.index, self.size = 0, 0
        self.generator = torch.Generator().manual_seed(seed)

    def insert(self, ep: EpisodeRecorder) -> None:
        i, L, dev = self.index, ep.length, self.device
        self.obs[i] = host_to_device(ep.obs, dev)
        self.state[i] = host_to_device(ep.state, dev)
        self.avail_actions[i] = host_to_device(ep.avail, dev)
        self.actions[i] = host_to_device(ep.actions, dev)
        self.reward[i] = host_to_device(ep.reward, dev)
        self.terminated[i] = host_to_device(ep.terminated, dev)
        self.truncated[i] = host_to_device(ep.truncated, dev)
        self.filled[i] = 0
        self.filled[i, :L] = 1
        self.lengths[i] = L
        self.index = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def can_sample(self, batch_size: int) -> bool:
        return self.size >= batch_size

    def sample(self, batch_size: int) -> EpisodeBatch:
        idx = torch.randperm(self.size, generator=self.generator, device="cpu")[:batch_size]  # without replacement
        lengths = self.lengths[idx]
        T = int(lengths.max())  # cut to the longest sampled episode
        idx = idx.to(self.device)
        return EpisodeBatch(
            obs=self.obs[idx, :T + 1], state=self.state[idx, :T + 1],
            avail_actions=self.avail_actions[idx, :T + 1], actions=self.actions[idx, :T],
            reward=self.reward[idx, :T], terminated=self.terminated[idx, :T],
            truncated=self.truncated[idx, :T], filled=self.filled[idx, :T], lengths=lengths)

    FIELDS = ("obs", "state", "avail_actions", "actions", "reward", "terminated", "truncated", "filled", "lengths")

    def state_dict(self) -> dict:
        """The stored episodes (only the filled slots) and the ring position."""
        return ring_state(self, self.FIELDS)

    def load_state_dict(self, d: dict) -> None:
        if "lengths" in d:
            load_ring(self, d, self.FIELDS)
            return
        load_ring(self, d, self.FIELDS[:-1])  # a checkpoint from before lengths were kept: read them off filled
        self.lengths[:self.size] = self.filled[:self.size].sum(1).to("cpu", torch.long)
