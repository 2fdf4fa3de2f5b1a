"""Pistonball env throughput: raw PettingZoo physics vs our flag-observation adapter.

Prints env steps (cycles, one action per piston) per second, random actions, for each piston count:
  raw      pistonball_v6.raw_env stepped one AEC ``step`` per piston per cycle, no observe() crops
  adapter  decomarl.envs.pistonball.PistonballEnv.step (same AEC loop + flag observations)
  ratio    raw / adapter (how many times slower the adapter is; target <= 1.5)
and, for reference, PettingZoo's own parallel_env with image observations (15 pistons only).

    python bench/pistonball_env.py --pistons 15 100 --seconds 5
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def bench_raw(n: int, seconds: float, seed: int = 0) -> float:
    from pettingzoo.butterfly import pistonball_v6
    env = pistonball_v6.raw_env(n_pistons=n, continuous=False, render_mode=None)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    raw_action = np.array([0, 2])  # same 2-action mapping as the adapter's default (down, up)
    cycles, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in raw_action[rng.integers(0, 2, n)]:
            env.step(a)
        cycles += 1
        if env.terminate or env.truncate:
            env.reset()
    rate = cycles / (time.perf_counter() - t0)
    env.close()
    return rate


def bench_adapter(n: int, seconds: float, seed: int = 0) -> float:
    from decomarl.envs.pistonball import PistonballEnv
    env = PistonballEnv(n_pistons=n)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    cycles, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, term, trunc, _ = env.step(rng.integers(0, 2, n))
        env.get_obs(), env.get_state(), env.get_avail_actions()  # what the runner reads each step
        cycles += 1
        if term or trunc:
            env.reset()
    rate = cycles / (time.perf_counter() - t0)
    env.close()
    return rate


def bench_parallel(n: int, seconds: float, seed: int = 0) -> float:
    from pettingzoo.butterfly import pistonball_v6
    env = pistonball_v6.parallel_env(n_pistons=n, continuous=False, render_mode=None)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    cycles, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        acts = {a: int(x) for a, x in zip(env.agents, rng.integers(0, 3, len(env.agents)))}
        _, _, terms, truncs, _ = env.step(acts)
        cycles += 1
        if not env.agents or any(terms.values()) or any(truncs.values()):
            env.reset()
    rate = cycles / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pistons", type=int, nargs="+", default=[15, 100])
    p.add_argument("--seconds", type=float, default=5.0, help="per measurement")
    p.add_argument("--no-parallel", action="store_true", help="skip PettingZoo's parallel_env reference")
    args = p.parse_args()
    print(f"{'pistons':>7} {'raw steps/s':>12} {'adapter steps/s':>16} {'raw/adapter':>12}")
    for n in args.pistons:
        raw = bench_raw(n, args.seconds)
        ad = bench_adapter(n, args.seconds)
        print(f"{n:>7} {raw:>12.1f} {ad:>16.1f} {raw / ad:>11.2f}x", flush=True)
    if not args.no_parallel:
        par = bench_parallel(15, args.seconds)
        print(f"reference: pettingzoo parallel_env, 15 pistons, image observations: {par:.1f} steps/s")


if __name__ == "__main__":
    main()
