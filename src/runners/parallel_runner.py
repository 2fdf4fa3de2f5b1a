"""Collects transitions from ``batch_size_run`` envs in lockstep, one episode per env per round,
each with its discounted return-to-go (γ = ``gamma``) once its episode has ended.

With more than one env each runs in its own worker process (``env_processes: false``: all in
this process, one after another, the same episodes); a single env runs in this process (no IPC
per step). Test episodes run in this process, one env per fixed seed, all
in lockstep so the actor does one batched forward per step.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ..components.obs_history import ObsHistory
from ..components.transition_buffer import TransitionChunk
from ..envs.base import EnvInfo
from ..errors import NonFiniteError
from ..registry import runners
from .episode_runner import summarise_tests, test_seeds
from .make_env import make_env
from .vec_env import InProcessVecEnv, SubprocVecEnv


def returns_to_go(rewards: list[np.ndarray], ids: list[np.ndarray], n_envs: int, gamma: float) -> np.ndarray:
    """G_t = r_t + γ G_{t+1} for every recorded step, each env's episode summed to its last step:
    ``rewards[k]`` holds step k's rewards of the envs ``ids[k]``; the result is ordered as their
    concatenation (the chunk's rows)."""
    acc, out = np.zeros(n_envs), []
    for r, i in zip(reversed(rewards), reversed(ids)):
        acc[i] = r + gamma * acc[i]
        out.append(acc[i].astype(np.float32))
    return np.concatenate(out[::-1])


@runners.register("parallel")
class ParallelRunner:
    collects = "transition"  # contracts.Runner: transitions of batch_size_run envs per round
    # key_readers: the config keys it reads
    reads_keys = frozenset({"batch_size_run", "env_processes", "env_step_timeout", "train_seeding", "test_seed", "test_seeding",
        "exploration_clock", "obs_history", "gamma"})
    def __init__(self, cfg: Any) -> None:
        self.cfg = cfg
        self.n_envs = int(cfg.batch_size_run)
        if self.n_envs > 1 and cfg.env_processes:
            self.vec: Any = SubprocVecEnv(cfg.to_dict(), self.n_envs, cfg.plugins, float(cfg.env_step_timeout))
        else:
            self.vec = InProcessVecEnv([make_env(cfg) for _ in range(self.n_envs)])
        self.test_vec = InProcessVecEnv([make_env(cfg, test=True) for _ in range(int(cfg.test_nepisode))])
        self.info: EnvInfo = self.vec.info()
        self.k = int(cfg.obs_history)
        self.t_env = 0
        self.episodes = 0
        self._first_round = True
        self.mac: Any = None

    def setup(self, mac: Any) -> None:
        self.mac = mac

    def _episodes(self, vec: Any, seeds: list[int | None], test_mode: bool) -> tuple[TransitionChunk | None, list[float], list[int]]:
        """One episode on each env of ``vec`` in lockstep; returns the transitions (training) and returns."""
        info, n = self.info, len(seeds)
        hist = ObsHistory(n, info.n_agents, info.obs_shape, info.n_actions, self.k)
        first = vec.reset(list(range(n)), seeds)
        obs = np.stack([o for o, _ in first]).astype(np.float32)
        state = np.stack([s for _, s in first]).astype(np.float32)
        feats = hist.features(obs)
        active = np.ones(n, dtype=bool)
        returns, lengths = np.zeros(n), np.zeros(n, dtype=np.int64)
        record: list[tuple] = []
        steps: list[np.ndarray] = []  # the env ids of each recorded step
        t_round = self.t_env  # exploration_clock: episode reads the count the round began at
        per_step = test_mode or self.cfg.exploration_clock == "step"
        while active.any():
            ids = np.flatnonzero(active)
            t = self.t_env if per_step else t_round
            actions = self.mac.select_actions(torch.from_numpy(feats[ids]), None, t, test_mode).cpu().numpy()
            if not np.isfinite(actions).all():
                raise NonFiniteError(f"non-finite action from the actor at t_env {self.t_env}"
                                     f"{' (test episode)' if test_mode else ''}; run stopped")
            results = vec.step(ids, actions)
            rew = np.array([r[0] for r in results], np.float32)
            term = np.array([r[1] for r in results], dtype=bool)
            trunc = np.array([r[2] for r in results], dtype=bool)
            next_obs = np.stack([r[3] for r in results]).astype(np.float32)
            next_state = np.stack([r[4] for r in results]).astype(np.float32)
            hist.push(obs[ids], actions, ids)
            obs[ids], state_prev, state[ids] = next_obs, state[ids], next_state
            next_feats = hist.features(obs)[ids]
            if not test_mode:
                record.append((feats[ids], state_prev, actions, rew, term, next_feats, next_state))
                steps.append(ids)
                self.t_env += len(ids)
            feats[ids] = next_feats
            returns[ids] += rew
            lengths[ids] += 1
            done = term | trunc | (lengths[ids] >= info.episode_limit)
            active[ids[done]] = False
        chunk = None
        if record:
            chunk = TransitionChunk(*(np.concatenate([r[j] for r in record]) for j in range(7)))
            chunk.terminated = chunk.terminated.astype(np.float32)  # a time-limit cut is not terminal
            chunk.return_to_go = returns_to_go([r[3] for r in record], steps, n, float(self.cfg.gamma))
        return chunk, returns.tolist(), lengths.tolist()

    def run(self, test_mode: bool = False) -> tuple[TransitionChunk | None, list[float]]:
        """One collection round: an episode on every env; the run seed seeds the first round only
        (``train_seeding: each_episode``: every round). ``test_mode``: greedy actions, nothing
        recorded (no transitions), no steps or episodes counted."""
        seeds: list[int | None] = [None] * self.n_envs
        if (self._first_round or self.cfg.train_seeding == "each_episode") and not test_mode:
            seeds = [int(self.cfg.seed) + i for i in range(self.n_envs)]
            self._first_round = False
        chunk, returns, _ = self._episodes(self.vec, seeds, test_mode=test_mode)
        if not test_mode:
            self.episodes += self.n_envs
        return chunk, returns

    def run_tests(self) -> dict[str, float]:
        """The test episodes in lockstep on the test envs, one seed each; with ``test_seeding:
        first`` one after another on the first test env, only the first seeded."""
        seeds = test_seeds(self.cfg)
        if self.cfg.get("test_seeding", "each") != "first":
            _, returns, lengths = self._episodes(self.test_vec, seeds, test_mode=True)
            return summarise_tests(returns, lengths)
        returns, lengths = [], []
        for s in seeds:
            _, ret, length = self._episodes(self.test_vec, [s], test_mode=True)
            returns += ret
            lengths += length
        return summarise_tests(returns, lengths)

    def state_dict(self) -> dict:
        """Counters and every training env's random generator (test episodes are seeded afresh)."""
        return {"t_env": self.t_env, "episodes": self.episodes, "first_round": self._first_round,
                "env_rng": self.vec.rng_states()}

    def load_state_dict(self, d: dict) -> None:
        self.t_env, self.episodes, self._first_round = int(d["t_env"]), int(d["episodes"]), bool(d["first_round"])
        if all(s is not None for s in d["env_rng"]):
            self.vec.set_rng_states(d["env_rng"])

    def close(self) -> None:
        self.vec.close()
        self.test_vec.close()
