"""Run the test suite as N pytest processes side by side, one per core (``make test``).

    python tests/parallel_tier.py [-n 2] [pytest args ...]

Each process runs one shard (``--shard K/N``, conftest.py: whole test files, balanced by their number of tests),
its output kept in a file; a line is printed as each shard ends, then the output of every shard
that failed and each shard's summary line. The exit code is the first non-zero one.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time


def main(argv: list[str]) -> int:
    n = 2
    if argv[:1] == ["-n"]:
        n, argv = int(argv[1]), argv[2:]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    start, procs = time.perf_counter(), []
    with tempfile.TemporaryDirectory(prefix="decomarl_shards_") as tmp:
        for k in range(1, n + 1):
            log = open(os.path.join(tmp, f"shard{k}.log"), "w+")
            cmd = [sys.executable, "-m", "pytest", "tests", f"--shard={k}/{n}", "-p", "no:cacheprovider", *argv]
            procs.append((k, subprocess.Popen(cmd, cwd=root, stdout=log, stderr=subprocess.STDOUT), log))
        codes = {}
        for k, proc, log in procs:
            codes[k] = proc.wait()
            print(f"shard {k}/{n}: exit {codes[k]} after {time.perf_counter() - start:.0f} s", flush=True)
        for k, _, log in procs:
            log.seek(0)
            lines = log.read().splitlines()
            if codes[k] != 0:
                print(f"\n===== shard {k}/{n} output =====\n" + "\n".join(lines))
            print(f"shard {k}/{n}: {lines[-1] if lines else '(no output)'}")
            log.close()
    print(f"{n} shards in {time.perf_counter() - start:.0f} s")
    return next((c for c in codes.values() if c != 0), 0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
