"""One learner update of each method on the CPU and, where torch sees one, on a CUDA GPU.

For each case the real ``Trainer`` is built with ``device=<d>`` (15-piston Pistonball, the
method's own YAML), its buffer filled from real episodes, and ``--reps`` updates on one sampled
batch are timed by wall clock (``torch.cuda.synchronize`` around each on a GPU) after two
warm-up updates. Printed: the median ms per update on each device and the CPU / GPU ratio.

    python bench/devices.py [--reps 10] [--only qmix,jad3,dqn] [--threads 1]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import make_experiment  # noqa: E402

# name -> (alg, env, overrides, episodes to fill the buffer)
CASES: dict[str, tuple[str, str, dict, int]] = {
    "qmix": ("qmix", "pistonball", {}, 22),
    "transf_qmix": ("transf_qmix", "pistonball", {}, 34),
    "maddpg_discrete": ("maddpg_discrete", "pistonball", {}, 22),
    "dqn": ("dqn", "pistonball", {}, 3),
    "jad3": ("jad3", "pistonball_continuous", {"compile": False}, 2),
    "facmac": ("facmac", "pistonball_continuous", {"compile": False}, 2),
}


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def time_update(name: str, device: str, reps: int, threads: int) -> float:
    """Median wall ms of one ``learner.train`` on one batch, on ``device``."""
    alg, env, overrides, episodes = CASES[name]
    exp = make_experiment(threads, n_episodes=episodes, alg=alg, env=env,
                          overrides={**overrides, "device": device, "learning_starts": 0})
    try:
        batch = exp.buffer.sample(int(exp.cfg.batch_size))
        dev = torch.device(device)
        for _ in range(2):
            exp.learner.train(batch, 0)
        times = []
        for _ in range(reps):
            _sync(dev)
            t0 = time.perf_counter()
            exp.learner.train(batch, 0)
            _sync(dev)
            times.append(time.perf_counter() - t0)
        return 1000 * statistics.median(times)
    finally:
        exp.close()


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--reps", type=int, default=10)
    p.add_argument("--only", default=",".join(CASES), help="comma-separated cases: " + ", ".join(CASES))
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    args = p.parse_args()
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "none (cuda rows skipped)"
    print(f"torch {torch.__version__}, {args.threads} CPU thread(s), GPU: {gpu}")
    print(f"| case | {' | '.join(f'{d} ms' for d in devices)} |" + (" cpu / cuda |" if len(devices) > 1 else ""))
    print("|---|" + "---:|" * (len(devices) + (len(devices) > 1)))
    for name in args.only.split(","):
        ms = [time_update(name, d, args.reps, args.threads) for d in devices]
        ratio = f" {ms[0] / ms[1]:.2f}× |" if len(ms) > 1 else ""
        print(f"| {name} | {' | '.join(f'{m:.1f}' for m in ms)} |{ratio}", flush=True)


if __name__ == "__main__":
    main()
