"""JAD3 update time with 1 and 2 torch threads, alternated in one process (A/B on a noisy VM).

    python bench/threads_ab.py [ENV]        # default pistonball_continuous

Blocks of 150 updates (batch 100) alternate between the thread counts six times; prints the
median, min and max ms per update of each.
"""
from __future__ import annotations

import sys
import time

import torch

from continuous_training import experiment


def main() -> None:
    exp = experiment("jad3", sys.argv[1] if len(sys.argv) > 1 else "pistonball_continuous", {"batch_size_run": 1})
    while exp.buffer.size < 1000:
        chunk, _ = exp.runner.run()
        exp.buffer.insert(chunk)
    res: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(6):
        for nt in res:
            torch.set_num_threads(nt)
            for _ in range(20):
                exp.learner.train(exp.buffer.sample(100), 0)
            t = time.perf_counter()
            for _ in range(150):
                exp.learner.train(exp.buffer.sample(100), 0)
            res[nt].append((time.perf_counter() - t) / 150 * 1e3)
    for nt, v in res.items():
        v = sorted(v)
        print(f"threads {nt}: median {v[len(v) // 2]:.2f} ms/update (min {v[0]:.2f}, max {v[-1]:.2f})")
    exp.close()


if __name__ == "__main__":
    main()
