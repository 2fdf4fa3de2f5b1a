"""torch.profiler breakdown of one learner update on 15-piston Pistonball (QMIX unless ``--alg``):
a batch of ``--batch`` episodes whose longest has the full 125 steps, real episodes in the buffer.

    python bench/profile_learner.py --threads 1 --updates 5 --rows 25
    python bench/profile_learner.py --alg transf_qmix --batch 32 --updates 1

Prints the median process-CPU seconds of ``--updates`` timed updates, then the profiler's table
of one more update by self CPU.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import torch
from torch.profiler import ProfilerActivity, profile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import full_length_batch, make_experiment  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--alg", default="qmix", help="a discrete episode learner's --config (qmix, vdn, iql, transf_qmix)")
    p.add_argument("--batch", type=int, default=20, help="episodes per update")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--updates", type=int, default=5)
    p.add_argument("--rows", type=int, default=25)
    args = p.parse_args()
    exp = make_experiment(args.threads, n_episodes=args.batch + 2, alg=args.alg)
    batch = full_length_batch(exp, args.batch)
    print(f"{args.alg}: batch obs {tuple(batch.obs.shape)}, threads {torch.get_num_threads()}")
    exp.learner.train(batch, 0)  # warm-up
    times = []
    for _ in range(args.updates):
        t0 = time.process_time()
        exp.learner.train(batch, 0)
        times.append(time.process_time() - t0)
    print(f"update: median {statistics.median(times):.3f} s process CPU over {args.updates}")
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        exp.learner.train(batch, 0)
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=args.rows, max_name_column_width=40))
    exp.close()


if __name__ == "__main__":
    main()
