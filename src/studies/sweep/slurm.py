"""``--backend slurm``: the runs as one Slurm job array, submitted through submitit.

Each array task is a ``SlurmRunJob``. Slurm sends it SIGUSR2 ``--signal-delay`` seconds before
its time limit (or on preemption); submitit then calls ``checkpoint()``, which stops the run with
SIGTERM (the run saves a checkpoint and exits INTERRUPTED) and returns the same job for the
requeue. The requeued task continues the same run dir (see ``job.py``), up to
``--max-requeues`` times. The sweep waits for every task; a task that leaves the queue without a
result (cancelled, killed at its time limit, a node failure) is reported with the state Slurm
gave it.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from .job import RunJob, RunResult, failed_result
from .runs import RunSpec, SweepError

try:
    from submitit.helpers import Checkpointable, DelayedSubmission
except ImportError:  # the slurm extra is not installed: SlurmBackend.run says so
    Checkpointable = object  # type: ignore[assignment,misc]
    DelayedSubmission = Any  # type: ignore[assignment,misc]

ENDED = {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY", "BOOT_FAIL", "DEADLINE",
         "PREEMPTED", "SPECIAL_EXIT"}
GONE = "gone from the queue"


class SlurmRunJob(RunJob, Checkpointable):
    """A run as a checkpointable submitit job: stopped with a checkpoint, requeued, resumed."""

    def checkpoint(self, *args: Any, **kwargs: Any) -> DelayedSubmission:
        self.note("SIGUSR2 from Slurm (time limit near, or preemption): stopping the run to requeue it")
        self.stop()
        return super().checkpoint(*args, **kwargs)


def parse_time(text: str) -> int:
    """A Slurm time limit (``M``, ``M:S``, ``H:M:S``, ``D-H``, ``D-H:M``, ``D-H:M:S``) in whole minutes."""
    m = re.fullmatch(r"(?:(\d+)-)?(\d+)(?::(\d+))?(?::(\d+))?", text.strip())
    if not m:
        raise SweepError(f"--time {text}: expected minutes, H:M:S or D-H:M:S (as sbatch --time)")
    days, a, b, c = (int(g) if g else None for g in m.groups())
    if days is not None:  # D-H[:M[:S]]
        seconds = days * 86400 + a * 3600 + (b or 0) * 60 + (c or 0)
    elif c is not None:  # H:M:S
        seconds = a * 3600 + b * 60 + c
    elif b is not None:  # M:S
        seconds = a * 60 + b
    else:  # M
        seconds = a * 60
    if seconds <= 0:
        raise SweepError(f"--time {text}: must be longer than 0")
    return -(-seconds // 60)


@dataclass
class SlurmBackend:
    folder: str
    time: str = "48:00:00"
    partition: str | None = None
    cpus_per_task: int = 1
    gpus_per_task: int | None = None
    array_parallelism: int | None = None
    signal_delay: int = 120
    max_requeues: int = 3
    job_name: str = "decomarl"
    poll_s: float = 5.0

    name = "slurm"

    def job(self, run: RunSpec, log: str) -> RunJob:
        state = os.path.join(self.folder, os.path.basename(log) + ".run_dir")
        return SlurmRunJob(run, log, state, ignore_usr2=True, echo=True)

    def executor(self, n_jobs: int) -> Any:
        try:
            import submitit
        except ImportError:
            raise SweepError("--backend slurm needs submitit: pip install 'decomarl[slurm]'") from None
        if shutil.which("sbatch") is None:
            raise SweepError("--backend slurm: no sbatch on PATH (run the sweep where Slurm jobs are submitted)")
        os.makedirs(self.folder, exist_ok=True)
        ex = submitit.AutoExecutor(folder=self.folder, cluster="slurm", slurm_max_num_timeout=self.max_requeues)
        params: dict[str, Any] = {"timeout_min": parse_time(self.time), "cpus_per_task": self.cpus_per_task,
                                  "name": self.job_name, "slurm_signal_delay_s": self.signal_delay,
                                  "slurm_array_parallelism": self.array_parallelism or n_jobs}
        if self.partition:
            params["slurm_partition"] = self.partition
        if self.gpus_per_task:  # one run per array task, so per node is per task
            params["gpus_per_node"] = self.gpus_per_task
        ex.update_parameters(**params)
        return ex

    def run(self, jobs: list[RunJob]) -> Iterator[RunResult]:
        ex = self.executor(len(jobs))
        try:
            submitted = ex.submit_array(jobs)
        except Exception as e:  # noqa: BLE001 - submitit raises sbatch's own error text
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise SweepError(f"sbatch refused the jobs: {first}") from None
        array = submitted[0].job_id.split("_")[0]
        print(f"decomarl sweep: submitted Slurm job {array} ({len(jobs)} run{'s' * (len(jobs) != 1)}); "
              f"submitit files in {self.folder}", flush=True)
        pending = dict(zip(submitted, jobs))
        gone: dict[str, float] = {}  # task id -> when it was first seen ended without a result
        try:
            while pending:
                states = queue_states(array)
                for sj, job in list(pending.items()):
                    if sj.paths.result_pickle.exists():
                        del pending[sj]
                        yield self.result(sj, job)
                        continue
                    state = None if states is None else states.get(sj.job_id, GONE)
                    if state not in ENDED and state != GONE:
                        gone.pop(sj.job_id, None)
                        continue
                    first_seen = gone.setdefault(sj.job_id, time.time())
                    if time.time() - first_seen > 3 * self.poll_s:  # the result file had time to appear
                        del pending[sj]
                        yield failed_result(job, f"Slurm job {sj.job_id} ended {state} without a result; "
                                                 f"see {sj.paths.stdout}")
                if pending:
                    time.sleep(self.poll_s)
        except KeyboardInterrupt:
            print(f"decomarl sweep: stopped waiting; the Slurm jobs go on (squeue -j {array}; scancel {array} "
                  f"ends them)", flush=True)
            raise

    def result(self, sj: Any, job: RunJob) -> RunResult:
        error = sj.exception()
        if error is None:
            result: RunResult = sj.result()
            return result
        trace = str(error).split("----------------------")
        lines = [ln for ln in (trace[1] if len(trace) > 2 else str(error)).strip().splitlines() if ln.strip()]
        last = lines[-1] if lines else type(error).__name__
        reason = last.split("RunFailed: ", 1)[1] if "RunFailed: " in last else last  # "exit 1, FAILED"
        return failed_result(job, reason, where=f"Slurm job {sj.job_id}")


def queue_states(array: str) -> dict[str, str] | None:
    """``{task id: state}`` of a job array from squeue (None when squeue fails)."""
    try:
        out = subprocess.run(["squeue", "--noheader", "--array", "--states=all", f"--jobs={array}",
                              "--format=%i %T"], capture_output=True, text=True, timeout=60, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if out.returncode != 0:
        return None if "Invalid job id" not in out.stderr else {}
    return dict(line.split()[:2] for line in out.stdout.splitlines() if len(line.split()) >= 2)
