"""One run of a sweep as a job: ``src/main.py`` in a subprocess, whatever runs the job.

The child gets ``DECOMARL_RUN_DIR_FILE=<run_dir_file>`` and writes its run dir there when it
starts. A job started again (a Slurm requeue after a time limit or a preemption) reads that file
and continues the same run in place (``with resume=<run dir>``): one run record per run, however
many allocations it takes. When the earlier attempt left no checkpoint it starts afresh, and
when its run had already COMPLETED it is not run again. Lines starting ``decomarl.sweep:`` in
the run's log (and on the job's stdout) say which of these happened.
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

from .runs import RunSpec

RUN_DIR_FILE = "DECOMARL_RUN_DIR_FILE"  # read by src/main.py


@dataclass
class RunResult:
    """How one run ended, as the sweep reports it."""

    run: RunSpec
    ok: bool
    reason: str  # "COMPLETED", "exit 1", "job ended without a result (...)", ...
    run_dir: str | None
    log: str
    seconds: float = 0.0
    where: str = ""  # the node it ran on, where the backend knows

    @property
    def status(self) -> str:
        """The run record's status (COMPLETED, FAILED, INTERRUPTED, RUNNING) or ``no run dir``."""
        return run_status(self.run_dir) or "no run dir"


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


def read_run_dir(path: str) -> str | None:
    """The run dir a run wrote to ``path`` (None before it got that far)."""
    try:
        with open(path) as f:
            return f.read().strip() or None
    except OSError:
        return None


def has_checkpoint(run_dir: str) -> bool:
    from ..utils.checkpoint import (
        checkpoint_steps,  # torch: only where a job decides how to start
    )
    models = os.path.join(run_dir, "models")
    return os.path.isdir(models) and bool(checkpoint_steps(models))


def main_script() -> str:
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "main.py")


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
        line = f"decomarl.sweep: {message}"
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

    def previous_run(self) -> tuple[str | None, bool]:
        """-> (the run dir to resume or None, whether that run already COMPLETED)."""
        run_dir = read_run_dir(self.run_dir_file)
        if run_dir is None:
            if self.attempts > 1 or int(os.environ.get("SLURM_RESTART_COUNT", "0") or 0) > 0:
                self.note("the previous attempt wrote no run dir: starting a fresh run")
            return None, False
        if run_status(run_dir) == "COMPLETED":
            self.note(f"run {run_dir} already COMPLETED: not run again")
            return run_dir, True
        if not has_checkpoint(run_dir):
            self.note(f"run {run_dir} of the previous attempt has no checkpoint: starting a fresh run")
            return None, False
        return run_dir, False

    def __call__(self) -> RunResult:
        self.attempts += 1
        self.started = self.started or time.time()
        where = self._where()
        self.note(f"{self.run.describe()}: attempt {self.attempts}" + (f", {where}" if where else ""))
        resume, done = self.previous_run()
        if done:
            return RunResult(self.run, True, "COMPLETED", resume, self.log, time.time() - self.started, where)
        if resume:
            self.note(f"resuming {resume} in place")
        cmd = [sys.executable, main_script(), *self.run.argv(resume)]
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
        run_dir = read_run_dir(self.run_dir_file)
        status = run_status(run_dir)
        reason = "COMPLETED" if rc == 0 else f"exit {rc}" + (f", {status}" if status else "")
        result = RunResult(self.run, rc == 0, reason, run_dir, self.log, time.time() - self.started, where)
        self.note(f"{self.run.describe()}: {result.reason}")
        if not result.ok:
            raise RunFailed(result)
        return result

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
    return RunResult(job.run, False, reason, read_run_dir(job.run_dir_file), job.log, 0.0, where)


def outcome(job: RunJob, call: Any) -> RunResult:
    """``call()``'s result; a ``RunFailed`` or any other error as a failed ``RunResult``."""
    try:
        return call()
    except RunFailed as e:
        return e.result
    except Exception as e:  # noqa: BLE001 - whatever ended the job, it is reported, not raised
        first = (str(e).strip().splitlines() or [""])[0]
        return failed_result(job, f"{type(e).__name__}: {first}")
