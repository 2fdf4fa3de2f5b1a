"""``python -m decomarl sweep --config=jad3 --env-config=pistonball_continuous --seeds 1 2 3
[--grid actor_update=individual,joint ...] [--backend local|slurm|ray ...] [with key=value ...]``.

Every grid point × seed is an ordinary ``src/main.py`` run (its own Sacred run dir), through the
backend the flags name: ``local`` (this machine, ``--parallel`` at once), ``slurm`` (one job array;
time limits end in a checkpoint and a requeue that continues the same run) or ``ray`` (tasks
on a running cluster). ``--seeds-per-job K`` trains up to K of a grid point's seeds in one process
(``seeds=[...]``: one run dir per seed, a requeued job resumes them together). Every config is
checked before any run starts. Console output of each run
goes to ``<local_results_path>/sweeps/<env>_<alg>[_<overrides>]_s<seed>.log`` (an existing log
is never overwritten: ``.1``, ``.2`` ... are appended). At the end the runs that did not
complete are listed with the one command that re-runs exactly those (``--only``); the exit code
is then 1.
"""
from __future__ import annotations

import argparse
import sys

from .backends import (
    add_backend_args,
    execute,
    make_backend,
    replace_only,
    report,
    validate_runs,
)
from .runs import SweepError, expand, parse_grid, results_path, select


def parse(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    own, updates = (argv[:argv.index("with")], argv[argv.index("with") + 1:]) if "with" in argv else (argv, [])
    ap = argparse.ArgumentParser(prog="python -m decomarl sweep", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", required=True, help="the algorithm (config/algs/<name>.yaml or a YAML path)")
    ap.add_argument("--env-config", required=True, help="the env (config/envs/<name>.yaml or a YAML path)")
    ap.add_argument("--seeds", type=int, nargs="+", required=True, help="one run per seed (and grid point)")
    ap.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                    help="an override with several values; several --grid: their cartesian product")
    ap.add_argument("--only", nargs="+", metavar="ID", help="only these runs (ids as the sweep lists them)")
    add_backend_args(ap)
    return ap.parse_args(own), updates


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args, updates = parse(argv)
    try:
        runs = expand(args.config, args.env_config, updates, parse_grid(args.grid), args.seeds,
                      seeds_per_job=args.seeds_per_job or 1)
        runs = select(runs, args.only)
        backend = make_backend(args, results=results_path(updates), job_name=f"{args.env_config}_{args.config}")
        validate_runs(runs, here=backend.name == "local")
        results, interrupted = execute(runs, backend)
    except SweepError as e:
        print(f"decomarl sweep: error: {e}", file=sys.stderr)
        return 2
    return report(runs, results, lambda ids: ["-m", "decomarl", "sweep", *replace_only(argv, ids)], interrupted)
