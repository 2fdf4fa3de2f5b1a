"""Summarise Sacred runs: ``python -m decomarl summarise results/sacred/pistonball/qmix [...]``.

Prints one row per run (seed, final test return, mean of the last 5 tests, best, the first test
step reaching each ``--threshold``, e.g. ``--threshold 200 400 500``, wall-clock), then the mean
over runs (its threshold columns: how many runs reached each) and the standard deviation over
runs (ddof 0, numpy's default). ``--group-by actor_update`` adds a column per config key and a mean per distinct value (e.g. JAD3 individual vs joint,
which share one run folder); a key that older runs predate shows as ``(unset)`` there.
``--last actor_saturated critic_loss`` adds the last logged value of those metrics.

Each row shows the run's status: COMPLETED, FAILED, INTERRUPTED (stopped by a signal, resumable
with ``resume=<run dir>``) or RUNNING (live, or killed without a word), with ``+N resumes`` when it
was continued in place. Only COMPLETED runs go into the means unless ``--include-partial``; the
wall-clock of a resumed run is the sum of its attempts, not the time between first start and end.
"""
from __future__ import annotations

import argparse
import os
import sys
import time  # noqa: F401 - read_json's retry wait (tests patch summarise.time.sleep)
from datetime import datetime
from typing import Any, Sequence

import numpy as np

from ..records.run_files import RunBeingWritten, RunFileError, read_json, require_runs  # noqa: F401 - used by plot


class ToolError(SystemExit):
    """Bad input: one line (``decomarl summarise: error: ...``) and exit code 2."""

    def __init__(self, message: str) -> None:
        super().__init__(2)
        self.message = f"{PROG}: error: {message}"

    def __str__(self) -> str:
        return self.message


PROG = "decomarl summarise"


UNSET = "(unset)"


def summarise_run(path: str, thresholds: Sequence[float] = (90.0,), group_by: Sequence[str] = (),
                  last: Sequence[str] = ()) -> dict[str, Any]:
    """One run's row; ``first_reach``: per threshold, the first test step at or above it (None: never)."""
    metrics = read_json(os.path.join(path, "metrics.json"))
    config = read_json(os.path.join(path, "config.json"))
    run = read_json(os.path.join(path, "run.json"))
    test = metrics.get("test_return_mean", {"steps": [], "values": []})
    steps, values = test["steps"], test["values"]
    reached = tuple(next((s for s, v in zip(steps, values) if v >= th), None) for th in thresholds)
    resumes = run.get("resumes", [])
    return {"run": path, "seed": config.get("seed"), "status": run.get("status"), "resumes": len(resumes),
            "wall_s": wall_clock(run),
            "final": values[-1] if values else float("nan"), "best": max(values) if values else float("nan"),
            "last5": float(np.mean(values[-5:])) if values else float("nan"),
            "first_reach": reached, "t_env": steps[-1] if steps else 0,
            "group": tuple(str(config_value(config, k)) for k in group_by),
            "last": tuple(metrics[k]["values"][-1] if metrics.get(k, {}).get("values") else None for k in last)}


def wall_clock(run: dict) -> float | None:
    """Seconds the run spent running: start to stop, less the gaps between a stop and its resume."""
    if not (run.get("start_time") and run.get("stop_time")):
        return None
    total, start = 0.0, run["start_time"]
    for r in run.get("resumes", []):
        if r.get("stopped"):
            total += (datetime.fromisoformat(r["stopped"]) - datetime.fromisoformat(start)).total_seconds()
        start = r["time"]
    return total + (datetime.fromisoformat(run["stop_time"]) - datetime.fromisoformat(start)).total_seconds()


def status_label(row: dict[str, Any]) -> str:
    """``COMPLETED``, ``INTERRUPTED +1 resume``, ... (``?`` when run.json has no status)."""
    n = row["resumes"]
    return f"{row['status'] or '?'}" + (f" +{n} resume{'s' if n > 1 else ''}" if n else "")


def config_value(config: dict, key: str) -> Any:
    """``config[key]``, with dotted keys for nested values (``env_args.n_pistons``); ``UNSET`` if absent."""
    value: Any = config
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            return UNSET
        value = value[part]
    return value


def group_stats(rows: list[dict[str, Any]]) -> dict[tuple, dict[str, Any]]:
    """Per distinct ``group`` value, in first-seen order: the run count ``n``, how many ``reached``
    each threshold, and the ``mean`` and ``std`` (ddof 0) of final / last5 / best / wall-clock."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r["group"], []).append(r)
    out = {}
    for g, rs in groups.items():
        walls = [r["wall_s"] for r in rs if r["wall_s"] is not None]
        out[g] = {"n": len(rs), "reached": [sum(f is not None for f in fs) for fs in zip(*(r["first_reach"] for r in rs))],
                  **{name: {**{k: float(stat([r[k] for r in rs])) for k in ("final", "last5", "best")},
                            "wall_s": float(stat(walls)) if walls else None}
                     for name, stat in (("mean", np.mean), ("std", np.std))}}
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", help="run dirs or folders of runs (e.g. results/sacred/pistonball/qmix)")
    ap.add_argument("--threshold", type=float, nargs="+", default=[90.0], metavar="RETURN",
                    help="test returns whose first reach is reported (one column each)")
    ap.add_argument("--group-by", nargs="+", default=[], metavar="KEY",
                    help="config keys (dotted for nested) to split the runs by")
    ap.add_argument("--last", nargs="+", default=[], metavar="METRIC",
                    help="logged metrics whose last value gets a column (e.g. actor_saturated)")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--include-partial", action="store_true",
                    help="put runs that did not complete (failed, interrupted, running) into the means too")
    args = ap.parse_args(argv)
    rows = []
    try:
        for p in require_runs(args.paths):
            try:
                rows.append(summarise_run(p, args.threshold, args.group_by, args.last))
            except RunBeingWritten as e:
                print(f"{PROG}: skipped {p}: {e} is not valid JSON (a live run writing it?)", file=sys.stderr)
    except RunFileError as e:
        raise ToolError(str(e)) from None
    for i, key in enumerate(args.group_by):
        if rows and all(r["group"][i] == UNSET for r in rows):
            raise ToolError(f"--group-by {key}: not in any run's config.json")
    for i, key in enumerate(args.last):
        if rows and all(r["last"][i] is None for r in rows):
            raise ToolError(f"--last {key}: no run logged it")
    header = ["run", *args.group_by, "seed", "status", "final", "last5", "best",
              *(f"first>={th:g}" for th in args.threshold), "t_env", "wall_s", *args.last]
    table = [[r["run"], *r["group"], str(r["seed"]), status_label(r), f"{r['final']:.2f}", f"{r['last5']:.2f}", f"{r['best']:.2f}",
              *(str(f or "-") for f in r["first_reach"]), str(r["t_env"]), _wall(r["wall_s"]),
              *("-" if v is None else f"{v:.3g}" for v in r["last"])] for r in rows]
    counted = rows if args.include_partial else [r for r in rows if r["status"] == "COMPLETED"]
    for g, st in group_stats(counted).items():
        for name, m in (("mean", st["mean"]), ("std", st["std"])):
            table.append([f"{name} of {st['n']}", *g, "", "", f"{m['final']:.2f}", f"{m['last5']:.2f}", f"{m['best']:.2f}",
                          *(f"{k}/{st['n']}" if name == "mean" else "" for k in st["reached"]), "", _wall(m["wall_s"]),
                          *[""] * len(args.last)])
    print(format_table(header, table, args.markdown))
    left_out = len(rows) - len(counted)
    if left_out:
        print(f"{left_out} run(s) not COMPLETED are left out of the means (--include-partial puts them in)")


def _wall(seconds: float | None) -> str:
    return f"{seconds:.0f}" if seconds is not None else "-"


def format_table(header: list[str], rows: list[list[str]], markdown: bool = False) -> str:
    """Fixed-width text (the first column left-aligned, the rest right-aligned) or a Markdown table."""
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|---|" + "---:|" * (len(header) - 1)]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    return "\n".join(" ".join(c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in enumerate(zip(line, widths)))
                     for line in [header, *rows])


if __name__ == "__main__":
    try:
        main()
    except ToolError as e:
        print(e, file=sys.stderr)
        sys.exit(2)
