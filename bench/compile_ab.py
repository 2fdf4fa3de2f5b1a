"""A learner's update time eager against compiled losses, at 1 and 2 torch threads, alternated in one
process (A/B on a noisy VM).

    python bench/compile_ab.py [ENV] [--alg jad3] [--rounds 6]     # default pistonball_continuous

Two learners (``compile: false`` and ``true``, same seed) train from one filled buffer. Blocks
of 150 updates (batch 100) cycle through the four (compile, threads) variants ``--rounds``
times; prints the median, min and max ms per update of each, and the compile time.
"""
from __future__ import annotations

import argparse
import time

import torch

from continuous_training import experiment


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("env", nargs="?", default="pistonball_continuous")
    ap.add_argument("--alg", default="jad3")
    ap.add_argument("--rounds", type=int, default=6)
    args = ap.parse_args()
    exps = {c: experiment(args.alg, args.env, {"batch_size_run": 1, "compile": c}) for c in (False, True)}
    buffer = exps[False].buffer
    while buffer.size < 1000:
        chunk, _ = exps[False].runner.run()
        buffer.insert(chunk)
    t = time.perf_counter()
    exps[True].learner.train(buffer.sample(100), 0)
    print(f"{args.alg} on {args.env}: first compiled update (the compile) {time.perf_counter() - t:.1f} s")
    res: dict[tuple[bool, int], list[float]] = {(c, nt): [] for c in (False, True) for nt in (1, 2)}
    for _ in range(args.rounds):
        for c, nt in res:
            torch.set_num_threads(nt)
            learner = exps[c].learner
            for _ in range(20):
                learner.train(buffer.sample(100), 0)
            t = time.perf_counter()
            for _ in range(150):
                learner.train(buffer.sample(100), 0)
            res[c, nt].append((time.perf_counter() - t) / 150 * 1e3)
    for (c, nt), v in res.items():
        v = sorted(v)
        print(f"compile {str(c).lower():5s} threads {nt}: median {v[len(v) // 2]:.2f} ms/update "
              f"(min {v[0]:.2f}, max {v[-1]:.2f})")
    for e in exps.values():
        e.close()


if __name__ == "__main__":
    main()
