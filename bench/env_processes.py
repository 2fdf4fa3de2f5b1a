"""Whole runs with the envs in worker processes against the envs in the run's own process.

Each variant is one real run (``python src/main.py``, file observer into a temporary dir),
the two alternating ``--rounds`` times; ``--cores 0`` pins a run to CPU 0 (``taskset``: one run
per core), ``--cores all`` leaves it the whole machine. Prints each run's wall-clock and env
steps/s, then the median per variant and the ratio.

    python bench/env_processes.py [--config jad3] [--env-config swimmer_10x2] [--t-max 24000]
                                  [--rounds 2] [--cores 0|all] [with key=value ...]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import main_py_wall  # noqa: E402


def one_run(args: argparse.Namespace, in_workers: bool, out: str) -> float:
    """Wall-clock seconds of one whole run (start-up, training, tests) with ``env_processes``."""
    return main_py_wall(args.config, args.env_config, [f"t_max={args.t_max}", f"env_processes={in_workers}", "seed=1",
                        *args.overrides], out, args.cores)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="jad3")
    p.add_argument("--env-config", default="swimmer_10x2")
    p.add_argument("--t-max", type=int, default=24000)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--cores", default="0", help="a CPU list for taskset (e.g. 0), or 'all'")
    p.add_argument("overrides", nargs="*", help="with key=value ... (after the word 'with')")
    args = p.parse_args()
    if args.overrides and args.overrides[0] == "with":
        args.overrides = args.overrides[1:]
    walls: dict[str, list[float]] = {"workers": [], "in_process": []}
    out = tempfile.mkdtemp(prefix="env_processes_")
    try:
        for r in range(args.rounds):
            order = ("workers", "in_process") if r % 2 == 0 else ("in_process", "workers")
            for name in order:
                wall = one_run(args, name == "workers", out)
                walls[name].append(wall)
                print(f"round {r + 1} {name:10s} {wall:7.1f} s  {args.t_max / wall:6.0f} env steps/s", flush=True)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    med = {k: statistics.median(v) for k, v in walls.items()}
    print(f"\n{args.config} on {args.env_config}, {args.t_max} steps, cores {args.cores}: median wall "
          f"workers {med['workers']:.1f} s, in this process {med['in_process']:.1f} s, "
          f"ratio {med['workers'] / med['in_process']:.2f}x")


if __name__ == "__main__":
    main()
