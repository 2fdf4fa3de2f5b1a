"""K seeds in one process (``seeds=[...]``) against K separate runs two at a time.

    python bench/seeds.py [--k 1 2 5] [--t-max 3000] [--reps 2] [--config jad3] [--env-config pistonball_continuous]

For each K, alternating in every repetition, it times (wall-clock, whole runs through
``src/main.py``): ``joint`` (one process, ``replica_update=joint``: the replicas' losses as one
vmapped computation), ``each`` (one process, replica by replica) and ``separate`` (K processes
``seed=<s>``, at most two at a time, as a 2-core machine would run them). Tests are reduced to the
first and the last (``test_interval`` = t_max, 5 episodes). Prints env steps/s summed over the
K seeds and each variant's ratio to ``separate``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAIN = os.path.join(ROOT, "src", "main.py")


def run_all(argvs: list[list[str]], parallel: int) -> float:
    """Wall-clock of running every ``src/main.py`` argv, ``parallel`` at a time."""
    start, pending, running = time.perf_counter(), list(argvs), []
    while pending or running:
        while pending and len(running) < parallel:
            running.append(subprocess.Popen([sys.executable, MAIN, *pending.pop(0)], stdout=subprocess.DEVNULL,
                                            stderr=subprocess.PIPE, text=True))
        for p in list(running):
            if p.poll() is not None:
                running.remove(p)
                if p.returncode != 0:
                    sys.exit(f"bench/seeds.py: a run failed:\n{p.stderr.read()[-2000:]}")
        time.sleep(0.05)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, nargs="+", default=[1, 2, 5])
    ap.add_argument("--t-max", type=int, default=3000)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--config", default="jad3")
    ap.add_argument("--env-config", default="pistonball_continuous")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as results:
        base = [f"--config={args.config}", f"--env-config={args.env_config}", "with", f"t_max={args.t_max}",
                f"test_interval={args.t_max}", "test_nepisode=5", "save_model=False", "use_tensorboard=False",
                "use_tqdm=False", f"local_results_path={results}"]
        rates: dict[tuple[int, str], list[float]] = {}
        for _ in range(args.reps):
            for k in args.k:
                seeds = list(range(1, k + 1))
                variants = {"joint": ([[*base, f"seeds={seeds}".replace(" ", ""), "replica_update=joint"]], 1),
                            "each": ([[*base, f"seeds={seeds}".replace(" ", ""), "replica_update=each"]], 1),
                            "separate": ([[*base, f"seed={s}"] for s in seeds], 2)}
                for name, (argvs, parallel) in variants.items():
                    rates.setdefault((k, name), []).append(k * args.t_max / run_all(argvs, parallel))
    print(f"{args.config} on {args.env_config}, {args.t_max} env steps per seed, median of {args.reps}")
    print(f"{'K':>3} {'variant':>9} {'env steps/s (all seeds)':>24} {'/ separate':>11}")
    for k in args.k:
        sep = statistics.median(rates[(k, "separate")])
        for name in ("joint", "each", "separate"):
            r = statistics.median(rates[(k, name)])
            print(f"{k:>3} {name:>9} {r:>24.1f} {r / sep:>10.2f}x")


if __name__ == "__main__":
    main()
