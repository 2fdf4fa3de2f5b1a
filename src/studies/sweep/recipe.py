"""Experiment recipes: ``experiments/<name>.yaml`` lists the runs of one study.

::

    description: what the study compares
    seeds: [1, 2, 3, 4, 5]         # every step's seeds (--seeds replaces them)
    seeds_per_job: 5               # optional: up to 5 seeds per process (--seeds-per-job replaces it)
    t_max: 100000                  # every step's budget (a step's own t_max replaces it)
    with: {test_interval: 5000}    # overrides for every run
    backend:                       # defaults under the command line's flags
      local: {parallel: 2}
      slurm: {time: "12:00:00", cpus_per_task: 1}   # quote times: YAML reads 12:00:00 as 43200
    summary: {group_by: [actor_update], threshold: 90}   # or threshold: [200, 400, 500]: a column each
    plots:
      - {metric: test_return_mean, group_by: [config, actor_update]}   # decomarl.studies.plot --group-by
    steps:
      - name: qmix_15
        config: qmix
        env_config: pistonball
        grid: {lr: [0.001, 0.0005]}     # optional: cartesian product × seeds
      - name: evaluate_100
        config: qmix
        env_config: pistonball
        with: {env_args.n_pistons: 100, evaluate: true, transfer_from: "@qmix_15"}

A value ``"@<step>"`` stands for the run dir of that earlier step's run with the same seed; the
step then runs after that one ends (and a run whose source did not complete is not started); its
runs take one seed each whatever ``seeds_per_job`` says, as each has its own source.
Overrides are ``key: value`` with dotted keys or nested mappings (``env_args: {n_pistons: 100}``).
"""
from __future__ import annotations

import ast
import os
from dataclasses import dataclass, field, replace
from typing import Any

import yaml

from .backends import FLAGS, check_option
from .runs import RunSpec, SweepError, expand

TOP = {"description", "seeds", "seeds_per_job", "t_max", "with", "backend", "summary", "plots", "steps"}
STEP = {"name", "config", "env_config", "with", "grid", "t_max", "seeds"}
SUMMARY = {"group_by", "threshold"}
PLOT = {"metric", "group_by", "steps", "name"}


@dataclass
class Step:
    name: str
    config: str
    env_config: str
    updates: dict[str, str]  # key -> rendered value, in override order
    grid: list[tuple[str, list[str]]]
    seeds: list[int]
    refs: dict[str, str] = field(default_factory=dict)  # key -> the step whose run dir it takes
    seeds_per_job: int = 1

    def runs(self) -> list[RunSpec]:
        """This step's runs; a referring key holds ``@<step>`` until ``resolve``."""
        fixed = [f"{k}={v}" for k, v in self.updates.items()]
        return expand(self.config, self.env_config, fixed, self.grid, self.seeds, prefix=f"{self.name}/",
                      seeds_per_job=1 if self.refs else self.seeds_per_job)


@dataclass
class Recipe:
    path: str
    name: str
    description: str
    steps: list[Step]
    backend: dict[str, Any]
    summary: dict[str, Any]
    plots: list[dict[str, Any]]

    def step(self, name: str) -> Step:
        return next(s for s in self.steps if s.name == name)

    def levels(self) -> list[list[Step]]:
        """Steps in waves: a step runs in the wave after every step it refers to."""
        level: dict[str, int] = {}
        for s in self.steps:
            level[s.name] = 1 + max((level[r] for r in s.refs.values()), default=-1)
        return [[s for s in self.steps if level[s.name] == n] for n in range(max(level.values(), default=-1) + 1)]


def render(value: Any) -> str:
    """A YAML value as Sacred parses a ``with`` value back (strings that would read as another
    type are quoted)."""
    if isinstance(value, str):
        try:
            parsed = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            return value if value else "''"
        return value if isinstance(parsed, str) else repr(value)
    return repr(value)


def flatten(where: str, overrides: Any, prefix: str = "") -> dict[str, Any]:
    if overrides is None:
        return {}
    if not isinstance(overrides, dict):
        raise SweepError(f"{where}: expected a mapping of key: value")
    out: dict[str, Any] = {}
    for k, v in overrides.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(where, v, key + "."))
        else:
            out[key] = v
    return out


def _keys(where: str, d: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise SweepError(f"{where}: expected a mapping")
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise SweepError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(allowed))})")
    return d


def _seeds(where: str, seeds: Any) -> list[int]:
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and not isinstance(s, bool)
                                                           for s in seeds):
        raise SweepError(f"{where}: expected a list of integers")
    return seeds


def load_recipe(path: str, seeds: list[int] | None = None, cli_updates: list[str] = (),
                seeds_per_job: int | None = None) -> Recipe:
    """Read and check a recipe; ``seeds`` / ``cli_updates`` (``key=value``) / ``seeds_per_job``
    from the command line win."""
    try:
        with open(path) as f:
            raw = yaml.safe_load(f)
    except OSError as e:
        raise SweepError(f"{path}: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise SweepError(f"{path}: not a text file (binary data at byte {e.start})") from None
    except yaml.YAMLError as e:
        raise SweepError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    raw = _keys(path, raw, TOP)
    cli = {}
    for u in cli_updates:
        key, sep, value = u.partition("=")
        if not sep or not key:
            raise SweepError(f"'{u}': expected key=value after 'with'")
        cli[key] = value
    if not isinstance(raw.get("steps"), list) or not raw["steps"]:
        raise SweepError(f"{path}: steps: expected a list of steps")
    per_job = raw.get("seeds_per_job", 1) if seeds_per_job is None else seeds_per_job
    if isinstance(per_job, bool) or not isinstance(per_job, int) or per_job < 1:
        raise SweepError(f"{path}: seeds_per_job: expected an integer >= 1, got {per_job!r}")
    steps: list[Step] = []
    for i, s in enumerate(raw["steps"]):
        steps.append(replace(_step(f"{path}: steps[{i}]", s, raw, steps, cli, seeds, path), seeds_per_job=per_job))
    backend = _keys(f"{path}: backend", raw.get("backend") or {}, set(FLAGS))
    for name, opts in backend.items():
        for key, value in _keys(f"{path}: backend.{name}", opts or {}, set(FLAGS[name])).items():
            try:
                check_option(key, value)
            except SweepError as e:
                raise SweepError(f"{path}: backend.{name}.{key}: {str(e).split(': ', 1)[1]}") from None
    summary = _keys(f"{path}: summary", raw.get("summary") or {}, SUMMARY)
    thresholds = summary.get("threshold", 90.0)
    thresholds = thresholds if isinstance(thresholds, list) else [thresholds]
    if not thresholds or any(isinstance(t, bool) or not isinstance(t, (int, float)) for t in thresholds):
        raise SweepError(f"{path}: summary.threshold: expected a number or a list of numbers, got {summary['threshold']!r}")
    summary["threshold"] = [float(t) for t in thresholds]
    plots = raw.get("plots") or []
    if not isinstance(plots, list):
        raise SweepError(f"{path}: plots: expected a list of {{metric, group_by, steps, name}}")
    for i, p in enumerate(plots):
        _keys(f"{path}: plots[{i}]", p, PLOT)
        if not isinstance(p.get("metric"), str):
            raise SweepError(f"{path}: plots[{i}]: metric: required (e.g. test_return_mean)")
        for name in p.get("steps") or []:
            if name not in (s.name for s in steps):
                raise SweepError(f"{path}: plots[{i}]: steps: no step '{name}'")
    name = os.path.splitext(os.path.basename(path))[0]
    return Recipe(path, name, str(raw.get("description") or ""), steps, backend, summary, plots)


def _step(where: str, s: Any, raw: dict[str, Any], earlier: list[Step], cli: dict[str, str],
          seeds: list[int] | None, path: str) -> Step:
    """One entry of ``steps``; its overrides are the recipe's ``with`` <- ``t_max`` <- its own
    ``with`` <- the command line's, its grid a recipe-wide value gives way to."""
    s = _keys(where, s, STEP)
    for k in ("name", "config", "env_config"):
        if not isinstance(s.get(k), str) or not s[k]:
            raise SweepError(f"{where}: {k}: required (a string)")
    names = [t.name for t in earlier]
    if not s["name"].replace("_", "").replace("-", "").isalnum():
        raise SweepError(f"{where}: name '{s['name']}': letters, digits, _ and - only")
    if s["name"] in names:
        raise SweepError(f"{where}: name '{s['name']}' is used twice")
    own = flatten(f"{where}: with", s.get("with"))
    refs = {k: v[1:] for k, v in own.items() if isinstance(v, str) and v.startswith("@") and k not in cli}
    for key, ref in refs.items():
        if ref not in names:
            raise SweepError(f"{where}: with.{key}: @{ref} is not an earlier step")
        if earlier[names.index(ref)].grid:
            raise SweepError(f"{where}: with.{key}: @{ref} has a grid (several runs per seed); "
                             f"refer to a step with one run per seed")
    updates = {k: render(v) for k, v in flatten(f"{path}: with", raw.get("with")).items()}
    t_max = s.get("t_max", raw.get("t_max"))
    if t_max is not None:
        updates["t_max"] = render(t_max)
    updates.update({k: render(v) for k, v in own.items()})
    updates.update(cli)
    grid_raw = s.get("grid") or {}
    if not isinstance(grid_raw, dict) or not all(isinstance(v, list) and v for v in grid_raw.values()):
        raise SweepError(f"{where}: grid: expected key: [value, value, ...]")
    grid = [(k, [render(v) for v in vs]) for k, vs in flatten(f"{where}: grid", grid_raw).items()]
    for k, _ in grid:
        if k in own:
            raise SweepError(f"{where}: {k}: both in with and in grid; keep one")
        if k in cli:
            raise SweepError(f"with {k}=...: step {s['name']} has {k} in its grid")
        updates.pop(k, None)
    step_seeds = seeds or _seeds(f"{where}: seeds" if "seeds" in s else f"{path}: seeds",
                                 s.get("seeds", raw.get("seeds")))
    return Step(s["name"], s["config"], s["env_config"], updates, grid, list(step_seeds), refs)


def resolve(run: RunSpec, step: Step, run_dirs: dict[tuple[str, int], str | None]) -> RunSpec | str:
    """``run`` with each ``@<step>`` replaced by that step's run dir of the same seed, or the
    reason it cannot start (``run_dirs``: (step, seed) -> run dir of a COMPLETED run, or None)."""
    fixed = list(run.fixed)
    for key, ref in step.refs.items():
        source = run_dirs.get((ref, run.seeds[0]))
        if not source:
            return f"not started: its source run ({ref}, seed {run.seeds[0]}) did not complete"
        fixed = [f"{key}={source}" if u == f"{key}=@{ref}" else u for u in fixed]
    return replace(run, fixed=tuple(fixed))
