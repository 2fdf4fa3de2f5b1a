"""Run a study from its recipe: ``python -m decomarl experiment experiments/<name>.yaml
[--backend local|slurm|ray ...] [--seeds 1 2 3] [--out DIR] [--only ID ...] [with key=value ...]``.

The recipe's steps (``decomarl.studies.sweep.recipe`` describes the file) run through the sweep's
backends, in waves: a step that takes the run dirs of another (``"@<step>"``) runs once that one
has ended. Every config is checked before the first run starts. The output folder (default
``<local_results_path>/experiments/<name>``) then holds ``runs.json`` (each run: step, seeds, grid
point, run dirs, status, log), ``summary.md`` (``decomarl.studies.summarise``'s table per step) and the
recipe's plots (``decomarl.studies.plot``). The runs that did not complete are listed with the one
command that re-runs exactly those (``--only``; the other runs keep their entries in runs.json);
the exit code is then 1.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import json
import os
import subprocess
import sys
from dataclasses import replace
from typing import Any

from .sweep.backends import (
    add_backend_args,
    execute,
    make_backend,
    replace_only,
    report,
    validate_runs,
)
from .sweep.job import RunResult, run_seed
from .sweep.recipe import Recipe, Step, load_recipe, resolve
from .sweep.runs import RunSpec, SweepError, results_path, select
from ..records.run_files import RunBeingWritten, RunFileError, read_json


class Manifest:
    """``<out>/runs.json``: what each run of the study became."""

    def __init__(self, out: str, keep: bool) -> None:
        self.path = os.path.join(out, "runs.json")
        self.entries: dict[str, dict[str, Any]] = {}
        if keep and os.path.isfile(self.path):
            try:
                self.entries = read_json(self.path)
            except (RunFileError, RunBeingWritten) as e:
                raise SweepError(f"{e if isinstance(e, RunFileError) else f'{e}: not valid JSON'}") from None
            for e in self.entries.values():  # written before runs could train several seeds
                if "run_dirs" not in e:
                    e["run_dirs"], e["seeds"] = [e["run_dir"]] if e.get("run_dir") else [], [e["seed"]]

    def record(self, step: str, r: RunResult) -> None:
        self.entries[r.run.id] = {"step": step, "seeds": list(r.run.seeds), "point": list(r.run.point), "ok": r.ok,
                                  "status": r.status if r.run_dirs else None, "reason": r.reason,
                                  "run_dirs": r.run_dirs, "log": r.log}

    def completed(self) -> dict[tuple[str, int], str | None]:
        """(step, seed) -> the run dir of its COMPLETED run."""
        return {(e["step"], run_seed(d)): d for e in self.entries.values() if e["ok"] for d in e["run_dirs"]}

    def run_dirs(self, steps: list[str]) -> list[str]:
        return [d for e in self.entries.values() if e["step"] in steps for d in e["run_dirs"]]

    def save(self) -> None:
        os.makedirs(os.path.dirname(self.path), exist_ok=True)
        tmp = self.path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(self.entries, f, indent=2)
        os.replace(tmp, self.path)


def check_recipe(recipe: Recipe, here: bool = True) -> None:
    """Every step's configs as far as they are known before any run: a step taking an earlier
    step's run dir is checked without that key (and without ``evaluate``, which needs it)."""
    for step in recipe.steps:
        runs = step.runs()
        if step.refs:
            dropped = {*step.refs, "evaluate"}
            runs = [replace(r, fixed=tuple(u for u in r.fixed if u.split("=", 1)[0] not in dropped)) for r in runs]
        validate_runs(runs, here=here)


def run_waves(recipe: Recipe, wanted: set[str], backend: Any, manifest: Manifest) -> tuple[list[RunResult], bool]:
    """Each wave of steps as one batch of runs; -> (every result, whether Ctrl-C stopped it)."""
    results: list[RunResult] = []
    for wave in recipe.levels():
        ready: list[tuple[Step, RunSpec]] = []
        for step in wave:
            for run in step.runs():
                if run.id not in wanted:
                    continue
                resolved = resolve(run, step, manifest.completed())
                if isinstance(resolved, str):
                    r = RunResult(run, False, resolved, [], "")
                    print(f"{run.describe()}: {resolved}", flush=True)
                    manifest.record(step.name, r)
                    results.append(r)
                else:
                    ready.append((step, resolved))
        if not ready:
            continue
        validate_runs([run for step, run in ready if step.refs], here=backend.name == "local")  # the others passed check_recipe
        step_of = {run.id: step.name for step, run in ready}
        done, interrupted = execute([run for _, run in ready], backend)
        for r in done:
            manifest.record(step_of[r.run.id], r)
        manifest.save()
        results += done
        if interrupted:
            return results, True
    manifest.save()
    return results, False


def write_summary(recipe: Recipe, manifest: Manifest, out: str) -> str:
    """``<out>/summary.md``: per step, ``decomarl.studies.summarise``'s Markdown table of its runs."""
    from . import summarise

    thresholds = [str(t) for t in recipe.summary["threshold"]]
    parts = [f"# {recipe.name}", "", recipe.description, ""] if recipe.description else [f"# {recipe.name}", ""]
    for step in recipe.steps:
        dirs = manifest.run_dirs([step.name])
        parts += [f"## {step.name}: {step.config} on {step.env_config}", ""]
        if not dirs:
            parts += ["No run dirs.", ""]
            continue
        group_by = list(dict.fromkeys([k for k, _ in step.grid] + list(recipe.summary.get("group_by") or [])))
        args = [*dirs, "--markdown", "--threshold", *thresholds, *(["--group-by", *group_by] if group_by else [])]
        buf = io.StringIO()
        try:
            with contextlib.redirect_stdout(buf):
                summarise.main(args)
        except SystemExit as e:  # summarise's own one-line errors (a group-by key no run has, ...)
            buf.write(f"(no table: {e})\n")
        parts += [buf.getvalue().rstrip(), ""]
    path = os.path.join(out, "summary.md")
    with open(path, "w") as f:
        f.write("\n".join(parts) + "\n")
    return path


def write_plots(recipe: Recipe, manifest: Manifest, out: str) -> list[str]:
    """The recipe's figures through ``python -m decomarl plot``; a missing or failing plot tool
    is a message, not an error (the runs and the summary are there either way)."""
    written: list[str] = []
    if not recipe.plots:
        return written
    if importlib.util.find_spec("decomarl.studies.plot") is None:
        print("decomarl experiment: decomarl.studies.plot is not installed here: no figures "
              f"(the runs are in {manifest.path})", file=sys.stderr)
        return written
    for spec in recipe.plots:
        dirs = manifest.run_dirs(spec.get("steps") or [s.name for s in recipe.steps])
        if not dirs:
            continue
        figure = os.path.join(out, f"{spec.get('name') or spec['metric']}.png")
        group_by = list(spec.get("group_by") or [])
        cmd = [sys.executable, "-m", "decomarl.studies.plot", *dirs, "--metric", spec["metric"], "--out", figure,
               *(["--group-by", *group_by] if group_by else [])]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
            print(f"decomarl experiment: decomarl.studies.plot failed for {figure} (exit {proc.returncode}): {last}",
                  file=sys.stderr)
        else:
            written.append(figure)
    return written


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    own, updates = (argv[:argv.index("with")], argv[argv.index("with") + 1:]) if "with" in argv else (argv, [])
    ap = argparse.ArgumentParser(prog="python -m decomarl experiment", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recipe", help="experiments/<name>.yaml")
    ap.add_argument("--seeds", type=int, nargs="+", help="replace the recipe's seeds")
    ap.add_argument("--out", metavar="DIR", help="output folder (default <local_results_path>/experiments/<name>)")
    ap.add_argument("--only", nargs="+", metavar="ID", help="only these runs (ids as the experiment lists them, "
                                                          "or step names for all of a step's runs)")
    add_backend_args(ap)
    args = ap.parse_args(own)
    try:
        recipe = load_recipe(args.recipe, args.seeds, updates, seeds_per_job=args.seeds_per_job)
        all_runs = [run for step in recipe.steps for run in step.runs()]
        wanted = select(all_runs, args.only)
        results_root = results_path(recipe.steps[0].runs()[0].updates)
        out = os.path.abspath(args.out or os.path.join(results_root, "experiments", recipe.name))
        backend = make_backend(args, recipe.backend, results_root, job_name=recipe.name)
        check_recipe(recipe, here=backend.name == "local")
        manifest = Manifest(out, keep=bool(args.only))
        results, interrupted = run_waves(recipe, {r.id for r in wanted}, backend, manifest)
    except SweepError as e:
        print(f"decomarl experiment: error: {e}", file=sys.stderr)
        return 2
    summary = write_summary(recipe, manifest, out)
    figures = write_plots(recipe, manifest, out)
    print(f"decomarl experiment: runs in {manifest.path}; summary {summary}"
          + (f"; figures {', '.join(figures)}" if figures else ""), flush=True)
    return report(wanted, results, lambda ids: ["-m", "decomarl", "experiment", *replace_only(argv, ids)], interrupted,
                  prog="decomarl experiment")


if __name__ == "__main__":
    sys.exit(main())
