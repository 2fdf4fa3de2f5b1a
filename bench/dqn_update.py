"""Cost of one joint-action DQN update at 15 pistons (2^15 = 32,768 joint actions, 2 × 256 units,
batch 256) and of its two largest pieces, each beside the alternative it replaced, alternating.

    python bench/dqn_update.py --reps 10 --rounds 3
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Callable

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import make_experiment  # noqa: E402


def cpu_ms(fn: Callable[[], object], reps: int) -> float:
    """Process-CPU milliseconds per call (after two warm-up calls)."""
    for _ in range(2):
        fn()
    t = time.process_time()
    for _ in range(reps):
        fn()
    return (time.process_time() - t) / reps * 1e3


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--reps", type=int, default=10)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--pistons", type=int, default=15)
    args = p.parse_args()
    exp = make_experiment(1, n_episodes=3, alg="dqn", overrides={"env_args.n_pistons": args.pistons})
    learner = exp.learner
    batch = exp.buffer.sample(int(learner.cfg.batch_size))
    q_next = learner.mac.agent(batch.next_obs[:, 0]).detach()
    params = [torch.nn.Parameter(p.detach().clone()) for p in learner.params]
    for prm in params:
        prm.grad = torch.randn_like(prm)
    kernels = {k: torch.optim.Adam(params, lr=1e-3, eps=1e-4, **{k: True}) for k in ("foreach", "fused")}
    rows: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        for name, fn in (("update (learner.train)", lambda: learner.train(batch, 0)),
                         ("Adam step, foreach", kernels["foreach"].step), ("Adam step, fused", kernels["fused"].step),
                         ("argmax over joint actions", lambda: q_next.argmax(-1)),
                         ("max(-1).indices", lambda: q_next.max(-1).indices)):
            rows.setdefault(name, []).append(cpu_ms(fn, args.reps))
    print(f"{args.pistons} pistons, {q_next.shape[-1]} joint actions, batch {q_next.shape[0]}, "
          f"{sum(p.numel() for p in params):,} parameters, threads {torch.get_num_threads()}")
    for name, ms in rows.items():
        print(f"{name:28s} {min(ms):8.2f} ms (min of {len(ms)} rounds; all: {', '.join(f'{m:.1f}' for m in ms)})")
    exp.close()


if __name__ == "__main__":
    main()
