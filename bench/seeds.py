"""What K seeds of one configuration cost on this machine, run from one command.

Each variant is one real command, ``python src/main.py ... with seeds=[1..K] seeds_parallel=P
env_processes=E`` (every seed an ordinary run in its own process, ``P`` at a time; ``E``: the
envs in worker processes or in each run's process). Prints, per variant, the wall-clock, the env
steps per second summed over the seeds, the wall against one seed alone (``K = 1``, envs in its
process) and the baseline against the wall: ``K`` separate runs two at a time with the envs in
worker processes, ``ceil(K / 2)`` times the measured wall of two such runs at once.

    python bench/seeds.py [--config jad3] [--env-config swimmer_10x2] [--t-max 24000] [--k 1 3 5]
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import main_py_wall  # noqa: E402


def command_wall(args: argparse.Namespace, k: int, parallel: int, in_workers: bool, out: str) -> float:
    """Wall-clock seconds of one ``seeds=[1..k]`` command."""
    seeds = ",".join(str(s) for s in range(1, k + 1))
    return main_py_wall(args.config, args.env_config, [f"seeds=[{seeds}]", f"seeds_parallel={parallel}",
                        f"env_processes={in_workers}", f"t_max={args.t_max}"], out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="jad3")
    p.add_argument("--env-config", default="swimmer_10x2")
    p.add_argument("--t-max", type=int, default=24000)
    p.add_argument("--k", type=int, nargs="+", default=[1, 3, 5])
    args = p.parse_args()
    out = tempfile.mkdtemp(prefix="seeds_")
    rows = []
    try:
        wave = command_wall(args, 2, 2, True, out)  # two runs at once, envs in workers: the baseline's unit
        print(f"  K=2 parallel=2 env_processes=true: {wave:.1f} s", flush=True)
        for k in args.k:
            for parallel in sorted({k, min(k, 2)}, reverse=True):
                rows.append((k, parallel, False, command_wall(args, k, parallel, False, out)))
                print(f"  K={k} parallel={parallel} env_processes=false: {rows[-1][3]:.1f} s", flush=True)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    one = next((w for k, _, _, w in rows if k == 1), float("nan"))
    rows.append((2, 2, True, wave))
    print(f"\n{args.config} on {args.env_config}, {args.t_max} steps per seed; baseline: K separate runs two at a "
          f"time with the envs in workers = ceil(K/2) x {wave:.1f} s")
    print("| K | seeds_parallel | env_processes | wall s | env steps/s summed | wall / one seed | baseline / wall |")
    print("|---:|---:|---|---:|---:|---:|---:|")
    for k, parallel, in_workers, wall in sorted(rows):
        base = f"{math.ceil(k / 2) * wave / wall:.2f}" if k >= 2 else "-"  # K = 1: no pair to compare with
        print(f"| {k} | {parallel} | {str(in_workers).lower()} | {wall:.1f} | {k * args.t_max / wall:.0f} | "
              f"{wall / one:.2f} | {base} |")

if __name__ == "__main__":
    main()
