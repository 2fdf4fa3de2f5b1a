"""Runs one episode at a time on one env (recurrent methods), and the greedy test episodes."""
from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ..components.episode_buffer import EpisodeRecorder
from ..envs.base import EnvInfo, MultiAgentEnv
from ..registry import runners
from .make_env import make_env


def test_seeds(cfg: Any) -> list[int | None]:
    """The seeds of one test phase's episodes, the same at every test of every run:
    ``test_seeding: each``: test_seed + i for episode i (test_seed null: the run's seed); ``first``: test_seed for the first, None
    (continue the env's generator) for the rest, the episodes then run one after another on one
    env (the thesis's code)."""
    n = int(cfg.test_nepisode)
    seed = int(cfg.seed if cfg.get("test_seed") is None else cfg.test_seed)
    if cfg.get("test_seeding", "each") == "first":
        return [seed] + [None] * (n - 1)
    return [seed + i for i in range(n)]


def summarise_tests(returns: list[float], lengths: list[int]) -> dict[str, float]:
    return {"test_return_mean": float(np.mean(returns)), "test_return_std": float(np.std(returns)),
            "test_ep_length_mean": float(np.mean(lengths)), "test_ep_length_std": float(np.std(lengths))}


@runners.register("episode")
class EpisodeRunner:
    collects = "episode"  # contracts.Runner: one whole episode per round
    # key_readers: the config keys it reads
    reads_keys = frozenset({"train_seeding", "test_seed", "test_seeding", "exploration_clock"})
    """A training env (seeded once with the run seed) and a separate test env."""

    def __init__(self, cfg: Any) -> None:
        self.cfg = cfg
        self.env = make_env(cfg)
        self.test_env = make_env(cfg, test=True)
        self.info: EnvInfo = self.env.get_env_info()
        self.recorder = EpisodeRecorder(self.info)
        self.t_env = 0
        self.episodes = 0
        self._seed_next: int | None = int(cfg.seed)
        self.mac: Any = None

    def setup(self, mac: Any) -> None:
        self.mac = mac

    def run(self, test_mode: bool = False, env: MultiAgentEnv | None = None,
            seed: int | None = None) -> tuple[EpisodeRecorder, list[float]]:
        """One episode; training episodes advance ``t_env``. Returns the recorder and the return."""
        env = env or self.env
        if not test_mode:  # seed once, then the env's RNG runs on (train_seeding: each_episode: every time)
            seed = self._seed_next
            self._seed_next = int(self.cfg.seed) if self.cfg.train_seeding == "each_episode" else None
        obs, state = env.reset(seed=seed)
        rec = self.recorder
        rec.start(obs, state, env.get_avail_actions())
        self.mac.init_hidden(1)
        episode_return, done = 0.0, False
        per_step = self.cfg.exploration_clock == "step" and not test_mode
        while not done:
            t = self.t_env + rec.length if per_step else self.t_env  # what the ε schedule reads
            actions = self.mac.select_actions(torch.from_numpy(rec.obs[rec.length]).unsqueeze(0),
                                              torch.from_numpy(rec.avail[rec.length]).unsqueeze(0),
                                              t, test_mode)[0].cpu().numpy()
            reward, terminated, truncated, _ = env.step(actions)
            episode_return += reward
            done = terminated or truncated or rec.length + 1 >= self.info.episode_limit
            rec.add(actions, reward, terminated, done and not terminated,
                    env.get_obs(), env.get_state(), env.get_avail_actions())
        if not test_mode:
            self.t_env += rec.length
            self.episodes += 1
        return rec, [episode_return]

    def run_tests(self) -> dict[str, float]:
        """``test_nepisode`` greedy episodes on the test env, seeded as ``test_seeds`` says."""
        returns, lengths = [], []
        for s in test_seeds(self.cfg):
            rec, ret = self.run(test_mode=True, env=self.test_env, seed=s)
            returns += ret
            lengths.append(rec.length)
        return summarise_tests(returns, lengths)

    def state_dict(self) -> dict:
        """Counters and the training env's random generator (test episodes are seeded afresh)."""
        return {"t_env": self.t_env, "episodes": self.episodes, "seed_next": self._seed_next,
                "env_rng": [self.env.rng_state()]}

    def load_state_dict(self, d: dict) -> None:
        self.t_env, self.episodes, self._seed_next = int(d["t_env"]), int(d["episodes"]), d["seed_next"]
        if d["env_rng"][0] is not None:
            self.env.set_rng_state(d["env_rng"][0])

    def close(self) -> None:
        self.env.close()
        self.test_env.close()
