"""Summarise Sacred runs: ``python -m decomarl.summarise results/sacred/pistonball/qmix [...]``.

Prints one row per run (seed, final test return, mean of the last 5 tests, best, the first test
step reaching ``--threshold``, wall-clock) and the mean over runs. ``--group-by actor_update``
adds a column per config key and a mean per distinct value (e.g. JAD3 individual vs joint,
which share one run folder).
"""
from __future__ import annotations

import argparse
import json
import os
from datetime import datetime
from typing import Any

import numpy as np


def run_dirs(paths: list[str]) -> list[str]:
    """Run directories (holding metrics.json) given runs or folders of runs."""
    out = []
    for p in paths:
        if os.path.isfile(os.path.join(p, "metrics.json")):
            out.append(p)
        elif os.path.isdir(p):
            subs = sorted((d for d in os.listdir(p) if d.isdigit()), key=int)
            out += [os.path.join(p, d) for d in subs if os.path.isfile(os.path.join(p, d, "metrics.json"))]
        else:
            raise SystemExit(f"decomarl.summarise: error: {p}: no such run or folder")
    return out


def summarise_run(path: str, threshold: float) -> dict[str, Any]:
    with open(os.path.join(path, "metrics.json")) as f:
        metrics = json.load(f)
    with open(os.path.join(path, "config.json")) as f:
        config = json.load(f)
    with open(os.path.join(path, "run.json")) as f:
        run = json.load(f)
    test = metrics.get("test_return_mean", {"steps": [], "values": []})
    steps, values = test["steps"], test["values"]
    reached = next((s for s, v in zip(steps, values) if v >= threshold), None)
    wall = None
    if run.get("start_time") and run.get("stop_time"):
        wall = (datetime.fromisoformat(run["stop_time"]) - datetime.fromisoformat(run["start_time"])).total_seconds()
    return {"run": path, "seed": config.get("seed"), "status": run.get("status"),
            "final": values[-1] if values else float("nan"), "best": max(values) if values else float("nan"),
            "last5": float(np.mean(values[-5:])) if values else float("nan"),
            "first_reach": reached, "t_env": steps[-1] if steps else 0, "wall_s": wall}


def config_value(config: dict, key: str) -> Any:
    """``config[key]``, with dotted keys for nested values (``env_args.n_pistons``)."""
    value: Any = config
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            raise SystemExit(f"decomarl.summarise: error: --group-by {key}: not in the run's config.json")
        value = value[part]
    return value


def group_means(rows: list[dict[str, Any]]) -> dict[tuple, dict[str, float]]:
    """Mean final / last5 / best / wall-clock per distinct ``group`` value, in first-seen order."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(r["group"], []).append(r)
    out = {}
    for g, rs in groups.items():
        walls = [r["wall_s"] for r in rs if r["wall_s"] is not None]
        out[g] = {"n": len(rs), **{k: float(np.mean([r[k] for r in rs])) for k in ("final", "last5", "best")},
                  "wall_s": float(np.mean(walls)) if walls else None}
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", help="run dirs or folders of runs (e.g. results/sacred/pistonball/qmix)")
    ap.add_argument("--threshold", type=float, default=90.0, help="test return whose first reach is reported")
    ap.add_argument("--group-by", nargs="+", default=[], metavar="KEY",
                    help="config keys (dotted for nested) to split the runs by")
    args = ap.parse_args(argv)
    rows = []
    for p in run_dirs(args.paths):
        r = summarise_run(p, args.threshold)
        with open(os.path.join(p, "config.json")) as f:
            config = json.load(f)
        r["group"] = tuple(str(config_value(config, k)) for k in args.group_by)
        rows.append(r)
    gcols = "".join(f" {k[-12:]:>12s}" for k in args.group_by)
    print(f"{'run':50s}{gcols} {'seed':>10s} {'final':>7s} {'last5':>7s} {'best':>7s} "
          f"{'first>=' + str(args.threshold):>11s} {'t_env':>7s} {'wall_s':>7s}")
    for r in rows:
        wall = f"{r['wall_s']:.0f}" if r["wall_s"] is not None else "-"
        gvals = "".join(f" {v[-12:]:>12s}" for v in r["group"])
        print(f"{r['run'][-50:]:50s}{gvals} {str(r['seed']):>10s} {r['final']:7.2f} {r['last5']:7.2f} {r['best']:7.2f} "
              f"{str(r['first_reach'] or '-'):>11s} {r['t_env']:7d} {wall:>7s}")
    for g, m in group_means(rows).items():
        label = f"mean of {m['n']}"
        gvals = "".join(f" {v[-12:]:>12s}" for v in g)
        wall = f"{m['wall_s']:.0f}" if m["wall_s"] is not None else "-"
        print(f"{label:50s}{gvals} {'':>10s} {m['final']:7.2f} {m['last5']:7.2f} {m['best']:7.2f} "
              f"{'':>11s} {'':>7s} {wall:>7s}")


if __name__ == "__main__":
    main()
