"""QMIX update on 15-piston Pistonball with and without ``keep_freed_memory``: ms, minor page
faults and system time per update, each variant in its own process, alternating.

    python bench/allocator.py [--rounds 3] [--updates 30] [--batch 32]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def child(keep: bool, updates: int, batch: int) -> dict:
    from _common import full_length_batch, make_experiment
    from decomarl.utils.allocator import keep_freed_memory
    if keep:
        keep_freed_memory()
    exp = make_experiment(n_episodes=max(batch, 20), overrides={"batch_size": batch, "keep_freed_memory": False})
    b = full_length_batch(exp, batch)
    for _ in range(3):
        exp.learner.train(b, 0)
    r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    for _ in range(updates):
        exp.learner.train(b, 0)
    t1, r1 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF)
    return {"ms": 1000 * (t1 - t0) / updates, "faults": (r1.ru_minflt - r0.ru_minflt) / updates,
            "sys_ms": 1000 * (r1.ru_stime - r0.ru_stime) / updates}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--updates", type=int, default=30)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--child", choices=["keep", "default"])
    a = p.parse_args()
    if a.child:
        print(json.dumps(child(a.child == "keep", a.updates, a.batch)))
        return
    rows = []
    for r in range(a.rounds):
        for variant in ("default", "keep"):
            out = subprocess.run([sys.executable, __file__, "--child", variant, "--updates", str(a.updates),
                                  "--batch", str(a.batch)], capture_output=True, text=True, check=True)
            rows.append((variant, json.loads(out.stdout.strip().splitlines()[-1])))
            print(f"round {r} {variant:8s} " + "  ".join(f"{k} {v:8.1f}" for k, v in rows[-1][1].items()), flush=True)
    for variant in ("default", "keep"):
        vals = sorted(row["ms"] for v, row in rows if v == variant)
        faults = sorted(row["faults"] for v, row in rows if v == variant)
        print(f"{variant:8s} median {vals[len(vals) // 2]:.1f} ms/update, {faults[len(faults) // 2]:.0f} faults/update")


if __name__ == "__main__":
    main()
