"""One run of a sweep as a job: ``src/main.py`` in a subprocess, whatever runs the job.

The child gets ``DECOMARL_RUN_DIR_FILE=<run_dir_file>`` and lists its run dir there when it
starts (a run of several seeds: one line per seed's run dir). A job started again (a Slurm
requeue after a time limit or a preemption) reads that file and continues each run in place
(``with resume=<run dir>``, several: ``resume=[<dir>,...]`` in one process): one run record per
seed, however many allocations it takes. A seed whose earlier run left no checkpoint starts
afresh, and a run that had already COMPLETED is not run again. Lines starting ``decomarl sweep:``
in the run's log (and on the job's stdout) say which of these happened.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any

from ...records.run_dir_file import RUN_DIR_FILE, read_run_dirs, write_run_dirs
from .runs import RunSpec, seed_label


@dataclass
class RunResult:
    """How one run ended, as the sweep reports it."""

    run: RunSpec
    ok: bool
    reason: str  # "COMPLETED", "exit 1", "job ended without a result (...)", ...
    run_dirs: list[str]  # one per seed that got as far, in seed order
    log: str
    seconds: float = 0.0
    where: str = ""  # the node it ran on, where the backend knows

    @property
    def run_dir(self) -> str | None:
        """The run dir of a one-seed run (the first of several)."""
        return self.run_dirs[0] if self.run_dirs else None

    @property
    def status(self) -> str:
        """The run records' status (COMPLETED, FAILED, INTERRUPTED, RUNNING; several seeds: the
        first that is not COMPLETED) or ``no run dir``."""
        return runs_status(self.run_dirs) or "no run dir"


class RunFailed(RuntimeError):
    """The run exited non-zero; ``result`` says how (a job that fails is marked failed by its scheduler)."""

    def __init__(self, result: RunResult) -> None:
        super().__init__(result.reason)
        self.result = result


def run_status(run_dir: str | None) -> str | None:
    try:
        with open(os.path.join(run_dir or "", "run.json")) as f:
            return json.load(f).get("status")
    except (OSError, ValueError):
        return None


def runs_status(run_dirs: list[str]) -> str | None:
    """COMPLETED when every run is, else the first other status (None: no run dirs)."""
    statuses = [run_status(d) or "no run dir" for d in run_dirs]
    return next((st for st in statuses if st != "COMPLETED"), "COMPLETED") if statuses else None


def run_seed(run_dir: str) -> int | None:
    """The seed in a run dir's config.json (None when it is unreadable)."""
    try:
        with open(os.path.join(run_dir, "config.json")) as f:
            return int(json.load(f)["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def seed_ordered(run_dirs: list[str], seeds: tuple[int, ...]) -> list[str]:
    """``run_dirs`` in the order of ``seeds`` (a dir whose seed is unknown last)."""
    rank = {s: i for i, s in enumerate(seeds)}
    return sorted(run_dirs, key=lambda d: rank.get(run_seed(d), len(seeds)))


def has_checkpoint(run_dir: str) -> bool:
    from ...training.checkpoint import (
        checkpoint_steps,  # torch: only where a job decides how to start
    )
    models = os.path.join(run_dir, "models")
    return os.path.isdir(models) and bool(checkpoint_steps(models))


def main_script() -> str:
    return os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "main.py")


def _ignore_usr2() -> None:  # in the child between fork and exec
    signal.signal(signal.SIGUSR2, signal.SIG_IGN)


@dataclass
class RunJob:
    """Run ``run`` to its end; ``__call__`` returns its ``RunResult`` or raises ``RunFailed``.

    ``ignore_usr2``: the child ignores SIGUSR2, the warning Slurm sends to every process of a
    job before its time limit (the job itself stops the child with SIGTERM instead)."""

    run: RunSpec
    log: str
    run_dir_file: str
    cwd: str = field(default_factory=os.getcwd)
    echo: bool = False  # notes on stdout too (a scheduler's job log), not only in the run's log
    ignore_usr2: bool = False
    attempts: int = 0
    started: float = 0.0  # when the first attempt started (the seconds reported count from it)
    proc: Any = field(default=None, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:  # pickled into a requeue: the child is not part of it
        return {**self.__dict__, "proc": None}

    def note(self, message: str) -> None:
        line = f"decomarl sweep: {message}"
        if self.echo:
            print(line, flush=True)
        with open(self.log, "a") as f:
            f.write(line + "\n")

    def _where(self) -> str:
        job = os.environ.get("SLURM_JOB_ID")
        if not job:
            return ""
        task = os.environ.get("SLURM_ARRAY_TASK_ID")
        array = f" (array {os.environ.get('SLURM_ARRAY_JOB_ID')}_{task})" if task else ""
        return f"Slurm job {job}{array}, SLURM_RESTART_COUNT={os.environ.get('SLURM_RESTART_COUNT', '0')}"

    def previous_runs(self) -> tuple[list[str], tuple[int, ...], list[str]]:
        """-> (the run dirs to resume, the seeds to start afresh, the run dirs already COMPLETED)."""
        recorded = read_run_dirs(self.run_dir_file)
        if not recorded:
            if self.attempts > 1 or int(os.environ.get("SLURM_RESTART_COUNT", "0") or 0) > 0:
                self.note("the previous attempt wrote no run dir: starting a fresh run")
            return [], self.run.seeds, []
        resume, done, seen = [], [], set()
        for run_dir in seed_ordered(recorded, self.run.seeds):
            seed = run_seed(run_dir)
            if run_status(run_dir) == "COMPLETED":
                self.note(f"run {run_dir} already COMPLETED: not run again")
                done.append(run_dir)
            elif has_checkpoint(run_dir):
                resume.append(run_dir)
            else:
                self.note(f"run {run_dir} of the previous attempt has no checkpoint: starting a fresh run")
                continue
            seen.add(seed)
        write_run_dirs(self.run_dir_file, [*done, *resume])  # a seed started afresh adds its new dir
        return resume, tuple(s for s in self.run.seeds if s not in seen), done

    def __call__(self) -> RunResult:
        self.attempts += 1
        self.started = self.started or time.time()
        where = self._where()
        self.note(f"{self.run.describe()}: attempt {self.attempts}" + (f", {where}" if where else ""))
        resume, fresh, done = self.previous_runs()
        calls = [self.run.argv(resume=resume)] if resume else []
        if resume:
            self.note(f"resuming {', '.join(resume)} in place")
        if fresh and (done or resume):
            self.note(f"{seed_label(fresh)}: starting afresh")
        calls += [self.run.argv(seeds=fresh)] if fresh else []
        rc = next((rc for rc in (self.call(argv) for argv in calls) if rc != 0), 0)  # stops at the first failure
        run_dirs = seed_ordered(read_run_dirs(self.run_dir_file), self.run.seeds)
        status = runs_status(run_dirs)
        reason = "COMPLETED" if rc == 0 else f"exit {rc}" + (f", {status}" if status else "")
        result = RunResult(self.run, rc == 0, reason, run_dirs, self.log, time.time() - self.started, where)
        self.note(f"{self.run.describe()}: {result.reason}")
        if not result.ok:
            raise RunFailed(result)
        return result

    def call(self, argv: list[str]) -> int:
        """``src/main.py *argv`` as the child; -> its exit code."""
        cmd = [sys.executable, main_script(), *argv]
        env = {**os.environ, RUN_DIR_FILE: self.run_dir_file}
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                         cwd=self.cwd if os.path.isdir(self.cwd) else None,
                                         preexec_fn=_ignore_usr2 if self.ignore_usr2 else None)  # noqa: PLW1509
            try:
                while self.proc.returncode is None and self.proc.poll() is None:
                    time.sleep(0.5)  # not wait(): a signal handler may have to reap the child (stop())
            except BaseException:  # cancelled (KeyboardInterrupt) or requeued (SystemExit): never orphan the run
                self.stop()
                raise
        rc = self.proc.returncode
        self.proc = None
        return rc

    def stop(self) -> None:
        """SIGTERM to the run (it saves a checkpoint and exits INTERRUPTED), then wait for it.

        Safe inside a signal handler that interrupted ``__call__``: the child is reaped with
        ``os.waitpid``, not through ``Popen``'s lock, which the interrupted frame may hold."""
        proc = self.proc
        if proc is None or proc.returncode is not None:
            return
        try:
            proc.send_signal(signal.SIGTERM)
            while True:
                pid, status = os.waitpid(proc.pid, 0)
                if pid == proc.pid:
                    proc.returncode = os.waitstatus_to_exitcode(status)
                    break
        except (ChildProcessError, ProcessLookupError):  # already reaped
            pass
        self.note(f"run stopped (exit {proc.returncode})")


def failed_result(job: RunJob, reason: str, where: str = "") -> RunResult:
    """A failure the job could not report itself (it died, or its scheduler ended it)."""
    return RunResult(job.run, False, reason, seed_ordered(read_run_dirs(job.run_dir_file), job.run.seeds), job.log,
                     0.0, where)


def outcome(job: RunJob, call: Any) -> RunResult:
    """``call()``'s result; a ``RunFailed`` or any other error as a failed ``RunResult``."""
    try:
        return call()
    except RunFailed as e:
        return e.result
    except Exception as e:  # noqa: BLE001 - whatever ended the job, it is reported, not raised
        first = (str(e).strip().splitlines() or [""])[0]
        return failed_result(job, f"{type(e).__name__}: {first}")
