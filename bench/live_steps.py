"""The episodic learners' update on batches of mixed episode lengths: every padded step computed
(``padded``: the batch without its lengths, as before live steps) against only the steps each
episode has (``live``), on 15-piston Pistonball.

The buffer holds ``--episodes`` real Pistonball episodes of a ball-chasing policy (pistons left
of the ball go down, the others up; it reads the ball's position from the physics) whose every
action is replaced by a random one with probability ε, ε falling linearly from 1 to 0.05 over
the episodes as in training: the first episodes run to the 125-step limit, the last end in
10–40 steps. For each method, on the same sampled batches (the config's batch size):

* counted (deterministic): FLOPs of one update's forward and backward (``torch.utils.flop_counter``:
  matrix products and attention) and the aten ops it dispatches (forward, backward, clip, Adam);
* with ``--time``: the median process-CPU and wall ms per update, the two variants alternating in
  ``--rounds`` blocks of one update per batch (one torch thread; time only on a quiet machine).

    python bench/live_steps.py [--algs qmix vdn iql transf_qmix maddpg_discrete] [--episodes 300]
                               [--batches 3] [--time --rounds 5]

With a tree whose batches carry no lengths (before live steps) only ``padded`` runs.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from collections import Counter
from typing import Any

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import make_experiment  # noqa: E402


class OpCounter(TorchDispatchMode):
    """Counts the aten ops dispatched below autograd (what runs as kernels)."""

    def __init__(self) -> None:
        super().__init__()
        self.ops: Counter = Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        self.ops[str(func.overloadpacket)] += 1
        return func(*args, **(kwargs or {}))


def ball_chasing_episodes(exp: Any, n: int, seed: int = 0) -> list[int]:
    """Fill ``exp.buffer`` with ``n`` episodes of the ε-randomised ball-chasing policy; their lengths."""
    from decomarl.components.episode_buffer import EpisodeRecorder

    env, info = exp.runner.env, exp.runner.info
    raw = env._raw  # the PettingZoo physics: the ball's and the pistons' positions
    rng, rec, lengths = np.random.default_rng(seed), EpisodeRecorder(info), []
    for i in range(n):
        eps = 1.0 - 0.95 * i / max(1, n - 1)
        obs, state = env.reset(seed=seed + i)
        rec.start(obs, state, env.get_avail_actions())
        done = False
        while not done:
            chase = (env._piston_left + raw.piston_width / 2 > raw.ball.position[0] - 20).astype(np.int64)
            actions = np.where(rng.random(info.n_agents) < eps, rng.integers(0, info.n_actions, info.n_agents), chase)
            reward, terminated, truncated, _ = env.step(actions)
            done = terminated or truncated or rec.length + 1 >= info.episode_limit
            rec.add(actions, reward, terminated, done and not terminated, env.get_obs(), env.get_state(),
                    env.get_avail_actions())
        exp.buffer.insert(rec)
        lengths.append(rec.length)
    return lengths


def variants(batch: Any) -> dict[str, Any]:
    """``padded`` (no lengths: every step computed) and, where batches carry lengths, ``live``."""
    if not any(f.name == "lengths" for f in dataclasses.fields(batch)):
        return {"padded": batch}
    return {"padded": dataclasses.replace(batch, lengths=None), "live": batch}


def count(exp: Any, batch: Any) -> tuple[float, int]:
    """FLOPs and aten ops of one update."""
    ops = OpCounter()
    with FlopCounterMode(display=False) as flops, ops:
        exp.learner.train(batch, exp.runner.t_env)
    return flops.get_total_flops(), sum(ops.ops.values())


def time_blocks(exp: Any, batches: list[dict[str, Any]], rounds: int) -> dict[str, tuple[float, float]]:
    """Median process-CPU and wall ms per update of each variant, alternating blocks."""
    cpu: dict[str, list[float]] = {k: [] for k in batches[0]}
    wall: dict[str, list[float]] = {k: [] for k in batches[0]}
    for r in range(rounds):
        names = list(cpu) if r % 2 == 0 else list(cpu)[::-1]
        for name in names:
            for b in batches:
                c, w = time.process_time(), time.perf_counter()
                exp.learner.train(b[name], exp.runner.t_env)
                cpu[name].append(1e3 * (time.process_time() - c))
                wall[name].append(1e3 * (time.perf_counter() - w))
    return {k: (statistics.median(cpu[k]), statistics.median(wall[k])) for k in cpu}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algs", nargs="+", default=["qmix", "vdn", "iql", "transf_qmix", "maddpg_discrete"])
    ap.add_argument("--episodes", type=int, default=300, help="ball-chasing episodes in the buffer")
    ap.add_argument("--batches", type=int, default=3, help="sampled batches per method")
    ap.add_argument("--batch-size", type=int, default=0, help="episodes per batch (0: the config's)")
    ap.add_argument("--time", action="store_true", help="also time the variants (a quiet machine only)")
    ap.add_argument("--rounds", type=int, default=5, help="timed blocks per variant")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    for alg in args.algs:
        overrides = {"buffer_size": args.episodes}
        if args.batch_size:
            overrides["batch_size"] = args.batch_size
        exp = make_experiment(args.threads, n_episodes=0, overrides=overrides, alg=alg)
        try:
            lengths = ball_chasing_episodes(exp, args.episodes)
            q = np.percentile(lengths, [0, 25, 50, 75, 100]).astype(int).tolist()
            size = int(exp.cfg.batch_size)
            batches = [variants(exp.buffer.sample(size)) for _ in range(args.batches)]
            print(f"\n{alg}: {args.episodes} episodes, lengths min/q1/median/q3/max {q}; batch {size}; "
                  f"sampled batches' max_t {[b['padded'].max_t for b in batches]}, filled steps "
                  f"{[int(b['padded'].filled.sum()) for b in batches]}")
            counts = {k: [count(exp, b[k]) for b in batches] for k in batches[0]}
            timed = time_blocks(exp, batches, args.rounds) if args.time else {}
            for k, c in counts.items():
                gflop, ops = sum(f for f, _ in c) / len(c) / 1e9, sum(o for _, o in c) / len(c)
                line = f"  {k:7s} {gflop:8.3f} GFLOP per update  {ops:9.0f} aten ops per update"
                if k in timed:
                    line += f"  {timed[k][0]:9.1f} ms CPU  {timed[k][1]:9.1f} ms wall"
                print(line)
        finally:
            exp.close()


if __name__ == "__main__":
    main()
