"""JAD3 speed on continuous Pistonball 15 and Swimmer 10x2: a 100k-step run's update and loop rates.

Prints, per env: the raw adapter's env steps/s (random actions), the learner's updates/s in
isolation (batch 100 from a filled buffer), the whole training loop's env steps/s, and the
ratio of the whole loop to what the env rate and update rate allow together:
    allowed = 1 / (1/env_rate + update_to_data/update_rate).

    python bench/continuous_training.py [--steps 3000] [--envs pistonball_continuous swimmer_10x2] [--threads 1]
                                        [--compile true|false]
The first updates (which compile the losses with ``compile: true``) are timed apart.
"""
from __future__ import annotations

import argparse
import logging
import time

import numpy as np


def experiment(alg: str, env: str, overrides: dict):
    from decomarl.config.loader import build_config
    from decomarl.config.view import FrozenConfig
    from decomarl.registry import load_components
    from decomarl.training.trainer import Trainer
    from decomarl.records.logging import Logger, console_logger

    cfg = build_config(alg, env, {"seed": 0, "use_tensorboard": False, "use_tqdm": False, "save_model": False,
                                  "test_nepisode": 2, **overrides})
    load_components()
    log = console_logger()
    log.setLevel(logging.WARNING)
    return Trainer(FrozenConfig(cfg), Logger(log, None, None), None)


def raw_env_rate(exp, steps: int) -> float:
    env = exp.runner.vec.envs[0]
    info = env.get_env_info()
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(steps):
        _, te, tr, _ = env.step(rng.uniform(-1, 1, (info.n_agents, info.n_actions)).astype(np.float32))
        env.get_obs(), env.get_state()
        if te or tr:
            env.reset()
    return steps / (time.perf_counter() - t)


def update_rate(exp, updates: int) -> tuple[float, float]:
    """(updates/s once warm, seconds taken by the first 10 updates: the compile)."""
    while exp.buffer.size < 1000:
        chunk, _ = exp.runner.run()
        exp.buffer.insert(chunk)
    t = time.perf_counter()
    for _ in range(10):
        exp.learner.train(exp.buffer.sample(100), 0)
    warm_up = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(updates):
        exp.learner.train(exp.buffer.sample(100), 0)
    return updates / (time.perf_counter() - t), warm_up


def loop_rate(exp, steps: int) -> tuple[float, float]:
    """Whole loop: collect a round, then one update per new transition (or updates_per_round)."""
    runner, cfg = exp.runner, exp.cfg
    t0_env, n_upd = runner.t_env, 0
    t = time.perf_counter()
    while runner.t_env - t0_env < steps:
        chunk, _ = runner.run()
        exp.buffer.insert(chunk)
        for _ in range(int(cfg.updates_per_round) or chunk.n_samples):
            exp.learner.train(exp.buffer.sample(100), runner.t_env)
            n_upd += 1
    dt = time.perf_counter() - t
    return (runner.t_env - t0_env) / dt, n_upd / max(runner.t_env - t0_env, 1)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000, help="env steps for the env and loop timings")
    ap.add_argument("--updates", type=int, default=500)
    ap.add_argument("--envs", nargs="+", default=["pistonball_continuous", "swimmer_10x2"])
    ap.add_argument("--threads", type=int, default=1, help="torch_threads of the run")
    ap.add_argument("--compile", choices=["true", "false"], default="true", help="compile of the run")
    args = ap.parse_args()
    for env in args.envs:
        # one env in-process and one update per new transition: the thesis's Pistonball rule
        exp = experiment("jad3", env, {"batch_size_run": 1, "updates_per_round": 0, "torch_threads": args.threads,
                                       "compile": args.compile == "true"})
        env_r = raw_env_rate(exp, args.steps)
        upd_r, warm_up = update_rate(exp, args.updates)
        loop_r, utd = loop_rate(exp, args.steps)
        allowed = 1.0 / (1.0 / env_r + utd / upd_r)
        exp.close()
        print(f"{env:24s} threads {args.threads} compile {args.compile} (first 10 updates {warm_up:.1f} s) | raw env {env_r:8.0f} steps/s | isolated update {upd_r:6.1f} updates/s "
              f"({1000 / upd_r:.2f} ms) | whole loop {loop_r:6.1f} steps/s at {utd:.2f} updates/step | "
              f"allowed {allowed:6.1f} -> {100 * loop_r / allowed:.0f}% | 100k steps in {1e5 / loop_r / 60:.1f} min")


if __name__ == "__main__":
    main()
