"""The runs of a sweep: one config on one env over a grid of overrides × seeds.

A grid ``--grid actor_update=individual,joint --grid lr=1e-3,5e-4`` is the cartesian product of
its values (commas inside brackets belong to the value: ``actor_groups=[[0],[1,2]],shared``);
each point runs once per seed. Runs are numbered 1, 2, ... in that order (grid points outer,
seeds inner), so ``--only 3 7`` names the same runs again. With ``seeds_per_job`` K > 1 a run is
one process training up to K seeds of a grid point together (``seeds=[...]``: still one Sacred
run dir per seed), and the runs are numbered per process.
"""
from __future__ import annotations

import hashlib
import itertools
import os
import re
from dataclasses import dataclass

from ...errors import ConfigError


class SweepError(ConfigError):
    """Bad sweep input (a grid, an override, a run id, a recipe): one line, exit code 2."""


@dataclass(frozen=True)
class RunSpec:
    """One run: ``src/main.py --config=<config> --env-config=<env_config> with seed=<seed> <updates>``
    (several seeds: ``seeds=[...]``, one process training them together)."""

    id: str
    config: str
    env_config: str
    seeds: tuple[int, ...]
    fixed: tuple[str, ...] = ()  # key=value overrides shared by the sweep's runs
    point: tuple[str, ...] = ()  # key=value of this run's grid point

    @property
    def updates(self) -> tuple[str, ...]:
        return (*self.fixed, *self.point)

    def argv(self, resume: list[str] | tuple[str, ...] = (), seeds: tuple[int, ...] | None = None) -> list[str]:
        """``src/main.py``'s arguments: a fresh start of ``seeds`` (default: all of this run's), or
        ``resume``: continue those run dirs in place (several: together in one process)."""
        seeds = self.seeds if seeds is None else seeds
        if len(resume) > 1:
            return [f"--config={self.config}", f"--env-config={self.env_config}", "with", "use_tqdm=False",
                    *self.updates, f"resume=[{','.join(resume)}]"]
        seed = f"seed={seeds[0]}" if len(seeds) == 1 else f"seeds=[{','.join(map(str, seeds))}]"
        return [f"--config={self.config}", f"--env-config={self.env_config}", "with", seed,
                "use_tqdm=False", *self.updates, *(f"resume={d}" for d in resume)]

    def describe(self) -> str:
        """``[3] jad3 on pistonball_continuous, seed 2, actor_update=joint``: what tells it from the others."""
        return f"[{self.id}] {self.config} on {self.env_config}, {seed_label(self.seeds)}" + \
            (", " + " ".join(self.point) if self.point else "")


def seed_label(seeds: tuple[int, ...]) -> str:
    return f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {' '.join(map(str, seeds))}"


def split_values(text: str) -> list[str]:
    """``a,[1,2],b`` -> ``['a', '[1,2]', 'b']``: commas at bracket depth 0 separate values."""
    values, depth, current = [], 0, ""
    for ch in text:
        depth += ch in "[({"
        depth -= ch in "])}"
        if ch == "," and depth == 0:
            values.append(current)
            current = ""
        else:
            current += ch
    values.append(current)
    return values


def parse_grid(items: list[str]) -> list[tuple[str, list[str]]]:
    """``['lr=1e-3,5e-4', ...]`` -> ``[('lr', ['1e-3', '5e-4']), ...]``."""
    grid: list[tuple[str, list[str]]] = []
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise SweepError(f"--grid {item}: expected key=value1,value2,...")
        values = split_values(text)
        if any(v == "" for v in values):
            raise SweepError(f"--grid {item}: an empty value (two commas in a row, or one at an end)")
        if key in (k for k, _ in grid):
            raise SweepError(f"--grid {key}: given twice; list all its values in one --grid")
        grid.append((key, values))
    return grid


def check_updates(updates: list[str], grid: list[tuple[str, list[str]]]) -> None:
    """Every override is key=value, none sets the seed, none is also a grid key."""
    grid_keys = {k for k, _ in grid}
    for u in updates:
        key, sep, _ = u.partition("=")
        if not sep or not key:
            raise SweepError(f"'{u}': expected key=value after 'with'")
        if key in ("seed", "seeds"):
            raise SweepError(f"with {key}=...: the sweep sets each run's seed; use --seeds (and --seeds-per-job "
                             f"to train several in one process)")
        if key in grid_keys:
            raise SweepError(f"{key}: set both in 'with' and in --grid; keep one")
    if grid_keys & {"seed", "seeds"}:
        raise SweepError(f"--grid {min(grid_keys & {'seed', 'seeds'})}=...: use --seeds")


def expand(config: str, env_config: str, updates: list[str], grid: list[tuple[str, list[str]]],
           seeds: list[int], prefix: str = "", seeds_per_job: int = 1) -> list[RunSpec]:
    """Every grid point × seed as a ``RunSpec``, numbered ``<prefix>1``, ``<prefix>2``, ...;
    ``seeds_per_job`` K: each point's seeds in runs of up to K seeds each."""
    check_updates(updates, grid)
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"--seeds {' '.join(map(str, seeds))}: a seed is given twice")
    chunks = [tuple(seeds[i:i + seeds_per_job]) for i in range(0, len(seeds), seeds_per_job)]
    points = itertools.product(*[[f"{k}={v}" for v in values] for k, values in grid])
    combos = [(point, chunk) for point in points for chunk in chunks]
    return [RunSpec(f"{prefix}{i}", config, env_config, chunk, tuple(updates), point)
            for i, (point, chunk) in enumerate(combos, start=1)]


def select(runs: list[RunSpec], only: list[str] | None) -> list[RunSpec]:
    """The runs named by ``--only`` (all of them without it): a run id, or a step name for all
    of that step's runs (``jad3_individual`` = ``jad3_individual/1 ...``); an unknown one is an error."""
    if not only:
        return runs
    by_id = {r.id: r for r in runs}
    picked: list[str] = []
    for name in only:
        ids = [name] if name in by_id else [i for i in by_id if i.startswith(f"{name}/")]
        if not ids:
            raise SweepError(f"--only {name}: no such run or step (ids: {', '.join(by_id)})")
        picked += ids
    return [by_id[i] for i in dict.fromkeys(picked)]


def results_path(updates: list[str] | tuple[str, ...]) -> str:
    """The ``local_results_path`` the runs write to (the last override wins, as in Sacred)."""
    values = [u.split("=", 1)[1] for u in updates if u.startswith("local_results_path=")]
    return values[-1] if values else "results"


MAX_TAG = 160


def log_path(log_dir: str, env: str, alg: str, updates: list[str] | tuple[str, ...], seeds: tuple[int, ...]) -> str:
    """A log file name that says which run it is (``_s3``, ``_s1-2-3``) and does not exist yet."""
    tag = "".join("_" + re.sub(r"[^A-Za-z0-9._=,-]+", "-", u) for u in updates
                  if not u.startswith("local_results_path="))
    if len(tag) > MAX_TAG:  # a file name has 255 bytes at most: keep the start and a hash of the whole
        tag = tag[:MAX_TAG - 9] + "_" + hashlib.sha1(tag.encode()).hexdigest()[:8]
    base = os.path.join(log_dir, f"{env}_{alg}{tag}_s{'-'.join(map(str, seeds))}.log")
    path, n = base, 0
    while os.path.exists(path):
        n += 1
        path = f"{base}.{n}"
    return path
