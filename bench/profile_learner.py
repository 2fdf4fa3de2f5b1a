"""torch.profiler breakdown of one QMIX learner update (batch 20 x 125 steps x 15 agents, hidden 64).

    python bench/profile_learner.py --threads 1 --updates 5 --rows 25
"""
from __future__ import annotations

import argparse
import os
import sys

import torch
from torch.profiler import ProfilerActivity, profile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import full_length_batch, make_experiment  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--updates", type=int, default=5)
    p.add_argument("--rows", type=int, default=25)
    args = p.parse_args()
    exp = make_experiment(args.threads)
    batch = full_length_batch(exp)
    print(f"batch obs {tuple(batch.obs.shape)}, threads {torch.get_num_threads()}")
    for _ in range(2):
        exp.learner.train(batch, 0)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(args.updates):
            exp.learner.train(batch, 0)
    ka = prof.key_averages()
    print(ka.table(sort_by="self_cpu_time_total", row_limit=args.rows, max_name_column_width=40))
    exp.close()


if __name__ == "__main__":
    main()
