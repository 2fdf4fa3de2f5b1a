"""Run one config over several seeds: ``python -m decomarl.sweep --config=qmix --env-config=pistonball
--seeds 1 2 3 --parallel 2 [with key=value ...]``.

Each seed is an ordinary ``src/main.py`` run (its own Sacred run directory); ``--parallel`` runs
that many at once. Console output of each goes to
``<local_results_path>/sweeps/<env>_<alg>[_<overrides>]_s<seed>.log``; an existing log is never
overwritten (``.1``, ``.2`` ... are appended). Exits non-zero if any run failed.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time

MAIN = os.path.join(os.path.dirname(os.path.abspath(__file__)), "main.py")


def log_path(log_dir: str, env: str, alg: str, updates: list[str], seed: int) -> str:
    """A log file name that says which run it is and does not exist yet."""
    tag = "".join("_" + re.sub(r"[^A-Za-z0-9._=,-]+", "-", u) for u in updates if not u.startswith("local_results_path="))
    base = os.path.join(log_dir, f"{env}_{alg}{tag}_s{seed}.log")
    path, n = base, 0
    while os.path.exists(path):
        n += 1
        path = f"{base}.{n}"
    return path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    own, updates = (argv[:argv.index("with")], argv[argv.index("with") + 1:]) if "with" in argv else (argv, [])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--env-config", required=True)
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--parallel", type=int, default=1)
    args = ap.parse_args(own)
    results = next((u.split("=", 1)[1] for u in updates if u.startswith("local_results_path=")), "results")
    log_dir = os.path.join(results, "sweeps")
    os.makedirs(log_dir, exist_ok=True)
    pending = list(args.seeds)
    running: list[tuple[int, subprocess.Popen, float]] = []
    failed = []
    while pending or running:
        while pending and len(running) < args.parallel:
            seed = pending.pop(0)
            log = open(log_path(log_dir, args.env_config, args.config, updates, seed), "w")
            cmd = [sys.executable, MAIN, f"--config={args.config}", f"--env-config={args.env_config}",
                   "with", f"seed={seed}", "use_tqdm=False", *updates]
            running.append((seed, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT), time.time()))
        for item in list(running):
            seed, proc, start = item
            if proc.poll() is not None:
                running.remove(item)
                status = "ok" if proc.returncode == 0 else f"FAILED (exit {proc.returncode})"
                print(f"seed {seed}: {status} after {time.time() - start:.0f} s", flush=True)
                if proc.returncode != 0:
                    failed.append(seed)
        time.sleep(1.0)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
