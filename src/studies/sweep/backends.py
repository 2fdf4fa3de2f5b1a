"""The backend flags shared by ``decomarl.studies.sweep`` and ``decomarl.studies.experiment``, and running runs
through the chosen backend: per-run logs, one line per run as it ends, the failed runs listed
with the one command that re-runs exactly those."""
from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, Protocol

from ...training.signals import stop_signals_to
from .job import RunJob, RunResult
from .local import LocalBackend
from .ray_cluster import RayBackend
from .runs import RunSpec, SweepError, log_path, results_path
from .slurm import SlurmBackend

# flag (attribute name) -> the backend it belongs to
FLAGS = {"local": ("parallel",),
         "slurm": ("partition", "time", "cpus_per_task", "gpus_per_task", "array_parallelism", "folder", "signal_delay",
                   "max_requeues"),
         "ray": ("address", "num_cpus_per_run", "num_gpus_per_run")}


TYPES = {"parallel": int, "partition": str, "time": str, "cpus_per_task": int, "gpus_per_task": int,
         "array_parallelism": int, "folder": str, "signal_delay": int, "max_requeues": int, "address": str,
         "num_cpus_per_run": float, "num_gpus_per_run": float}


class Backend(Protocol):
    name: str

    def job(self, run: RunSpec, log: str) -> RunJob: ...

    def run(self, jobs: list[RunJob]) -> Iterator[RunResult]: ...


def add_backend_args(ap: argparse.ArgumentParser) -> None:
    """``--backend``, ``--seeds-per-job`` and each backend's own flags (None when not given, so a
    recipe can fill them)."""
    ap.add_argument("--backend", choices=list(FLAGS), default=None, help="where the runs go (default: local)")
    ap.add_argument("--seeds-per-job", type=positive_int, default=None, metavar="K",
                    help="train up to K seeds of a grid point in one process (seeds=[...], one run dir per seed; "
                         "default 1)")
    g = ap.add_argument_group("--backend local")
    g.add_argument("--parallel", type=int, metavar="N", help="runs at once on this machine (default 1)")
    g = ap.add_argument_group("--backend slurm (a job array through submitit)")
    g.add_argument("--partition", metavar="P", help="Slurm partition (default: the cluster's default)")
    g.add_argument("--time", metavar="T",
                   help="time limit of each allocation, as sbatch --time (48:00:00, 90, 2-00:00:00)")
    g.add_argument("--cpus-per-task", type=int, metavar="C", help="CPUs per run (default 1)")
    g.add_argument("--gpus-per-task", type=int, metavar="G",
                   help="GPUs per run (default none; the runs need `with device=cuda` to use them)")
    g.add_argument("--array-parallelism", type=int, metavar="K", help="array tasks running at once (default: all)")
    g.add_argument("--folder", metavar="DIR", help="submitit's job files (default <local_results_path>/sweeps/slurm)")
    g.add_argument("--signal-delay", type=int, metavar="S",
                   help="seconds before the time limit that a run is stopped with a checkpoint and requeued "
                        "(default 120; Slurm may signal up to 60 s earlier)")
    g.add_argument("--max-requeues", type=int, metavar="M", help="time-limit requeues per run at most (default 3)")
    g = ap.add_argument_group("--backend ray (an existing Ray cluster)")
    g.add_argument("--address", metavar="HOST:PORT", help="the Ray cluster's head (GCS) address")
    g.add_argument("--num-cpus-per-run", type=float, metavar="C", help="CPUs each run holds (default 1)")
    g.add_argument("--num-gpus-per-run", type=float, metavar="G",
                   help="GPUs each run holds, a fraction to share one (default none; runs need `with device=cuda`)")


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def make_backend(args: argparse.Namespace, defaults: dict[str, Any] | None = None, results: str = "results",
                 job_name: str = "decomarl") -> Backend:
    """The backend ``--backend`` names (local without it); ``defaults``: ``{backend: {flag: value}}``
    from a recipe, under the flags given. A flag of another backend is an error."""
    name = args.backend or "local"
    for other, keys in FLAGS.items():
        given = [k for k in keys if getattr(args, k, None) is not None]
        if other != name and given:
            raise SweepError(f"--{given[0].replace('_', '-')}: an option of --backend {other}, not {name}")
    opts = {**((defaults or {}).get(name) or {}),
            **{k: getattr(args, k) for k in FLAGS[name] if getattr(args, k) is not None}}
    for key, value in opts.items():
        check_option(key, value)
    if name == "local":
        return LocalBackend(**opts)
    if name == "slurm":
        if "time" not in opts:
            raise SweepError("--backend slurm needs --time (each allocation's limit, e.g. 48:00:00)")
        opts["folder"] = os.path.abspath(opts.get("folder") or os.path.join(results, "sweeps", "slurm"))
        return SlurmBackend(job_name=job_name, **opts)
    if "address" not in opts:
        raise SweepError("--backend ray needs --address HOST:PORT (the head of a running Ray cluster)")
    return RayBackend(**opts)


def check_option(key: str, value: Any) -> None:
    """A backend option (from a flag or a recipe) has its type and is positive where a count."""
    flag, kind = f"--{key.replace('_', '-')}", TYPES[key]
    if kind is str:
        if not isinstance(value, str):
            hint = " (quote a H:M:S time in YAML: unquoted it reads as a number)" if key == "time" else ""
            raise SweepError(f"{flag} {value!r}: expected a string{hint}")
        return
    numeric = (int, float) if kind is float else int
    if isinstance(value, bool) or not isinstance(value, numeric):
        raise SweepError(f"{flag} {value!r}: expected {'a number' if kind is float else 'an integer'}")
    if not (value > 0 or (value == 0 and key == "max_requeues")):
        raise SweepError(f"{flag} {value}: must be positive")


def validate_runs(runs: list[RunSpec], here: bool = True) -> None:
    """Check every distinct config as ``src/main.py`` would before its run starts (one line per error);
    ``here`` False (runs for a cluster): the GPU a run's ``device`` names is looked for where it runs."""
    from ...errors import ConfigError
    from ...main import prepare
    from ...registry import RegistryError

    seen = set()
    for run in runs:
        key = (run.config, run.env_config, run.updates)
        if key in seen:
            continue
        seen.add(key)
        try:
            prepare(run.argv(), here=here)
        except (ConfigError, RegistryError, ValueError, FileNotFoundError) as e:
            raise SweepError(f"{run.describe()}: {e}") from None


def describe_result(r: RunResult) -> str:
    where = f" on {r.where}" if r.where else ""
    head = f"{r.run.describe()}: {r.reason if r.ok else 'FAILED (' + r.reason + ')'}"
    tail = f"after {r.seconds:.0f} s{where}" if r.seconds else where.strip()
    place = dirs_label(r.run_dirs)
    return ", ".join(p for p in (head, tail, place, f"log {r.log}") if p)


def dirs_label(run_dirs: list[str]) -> str:
    """``run dir <d>``, ``run dirs <d1> <d2>``, or ``no run dir``."""
    return f"run dir{'s' * (len(run_dirs) > 1)} {' '.join(run_dirs)}" if run_dirs else "no run dir"


def execute(runs: list[RunSpec], backend: Backend) -> tuple[list[RunResult], bool]:
    """Run ``runs`` through ``backend``; one line per run as it ends. -> (the results, whether
    Ctrl-C stopped the wait before every run ended)."""
    jobs = []
    for run in runs:
        log_dir = os.path.join(results_path(run.updates), "sweeps")
        os.makedirs(log_dir, exist_ok=True)
        log = log_path(log_dir, run.env_config, run.config, run.updates, run.seeds)
        open(log, "a").close()  # the name is taken now: runs that would share it get .1, .2, ...
        jobs.append(backend.job(run, log))
    results: list[RunResult] = []
    try:
        with sigterm_as_ctrl_c():
            for r in backend.run(jobs):
                print(describe_result(r), flush=True)
                results.append(r)
    except KeyboardInterrupt:
        print(f"decomarl sweep: interrupted with {len(runs) - len(results)} of {len(runs)} runs not ended",
              file=sys.stderr, flush=True)
        return results, True
    return results, False


@contextmanager
def sigterm_as_ctrl_c() -> Iterator[None]:
    """While the sweep waits for its runs, SIGTERM (``kill``, a scheduler stopping the job that
    runs the sweep) stops it as Ctrl-C does: runs not started are dropped, running ones get
    SIGTERM, save a checkpoint and end INTERRUPTED (resumable), never left orphaned. SIGINT is
    caught here too: a sweep started in the background (``cmd &`` in a script) inherits SIGINT
    ignored, and ``kill -INT`` must stop it all the same."""
    def _interrupt(signum: int, frame: Any) -> None:  # noqa: ARG001 - signal handler signature
        raise KeyboardInterrupt

    with stop_signals_to(_interrupt):
        yield


def replace_only(argv: list[str], ids: list[str]) -> list[str]:
    """``argv`` with its ``--only ...`` replaced by ``--only <ids>`` (before any ``with``)."""
    own, rest = (argv[:argv.index("with")], argv[argv.index("with"):]) if "with" in argv else (argv, [])
    kept, skipping = [], False
    for a in own:
        if a == "--only":
            skipping = True
            continue
        if skipping and not a.startswith("-"):
            continue
        skipping = False
        if not a.startswith("--only="):
            kept.append(a)
    return [*kept, "--only", *ids, *rest]


def report(runs: list[RunSpec], results: list[RunResult], rerun: Callable[[list[str]], list[str]],
           interrupted: bool = False, prog: str = "decomarl sweep") -> int:
    """List the runs that failed or did not end, and the one command that re-runs exactly those.
    -> the exit code: 0 when every run COMPLETED, 130 after Ctrl-C or SIGTERM, else 1."""
    done = {r.run.id: r for r in results}
    bad = [r for r in runs if r.id not in done or not done[r.id].ok]
    if not bad:
        print(f"{prog}: all {len(runs)} runs COMPLETED", flush=True)
        return 0
    print(f"{prog}: {len(bad)} of {len(runs)} runs did not complete:", flush=True)
    for run in bad:
        r = done.get(run.id)
        parts = [r.reason, *([dirs_label(r.run_dirs)] if r.run_dirs else []), *([f"log {r.log}"] if r.log else [])] \
            if r else ["did not end"]
        print(f"  {run.describe()}: " + ", ".join(parts), flush=True)
    print("re-run exactly these:\n  " + shlex.join([sys.executable, *rerun([r.id for r in bad])]), flush=True)
    return 130 if interrupted else 1
