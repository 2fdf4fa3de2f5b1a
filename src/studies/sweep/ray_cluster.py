"""``--backend ray``: the runs as tasks on an existing Ray cluster (``--address HOST:PORT``).

Each run is one Ray task holding ``--num-cpus-per-run`` CPUs; the task runs ``src/main.py`` as a
subprocess, so no state of one run (torch threads, registries, Sacred) reaches another that
the same worker process takes next. Logs and run dirs are written where the runs' paths point:
on a cluster of several machines that is a shared file system.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from .job import RunFailed, RunJob, RunResult, failed_result
from .runs import RunSpec, SweepError


def run_on_node(job: RunJob) -> RunResult:
    """The Ray task: the job, with the node it ran on in its result."""
    import ray

    node = ray.util.get_node_ip_address()
    try:
        result = job()
    except RunFailed as e:
        e.result.where = f"Ray node {node}"
        raise
    result.where = f"Ray node {node}"
    return result


@dataclass
class RayBackend:
    address: str
    num_cpus_per_run: float = 1.0
    num_gpus_per_run: float | None = None

    name = "ray"

    def job(self, run: RunSpec, log: str) -> RunJob:
        return RunJob(run, log, log + ".run_dir")

    def run(self, jobs: list[RunJob]) -> Iterator[RunResult]:
        try:
            import ray
        except ImportError:
            raise SweepError("--backend ray needs ray: pip install 'decomarl[ray]'") from None
        try:
            ray.init(address=self.address, log_to_driver=False, logging_level="WARNING")
        except Exception as e:  # noqa: BLE001 - ConnectionError, auth errors, ...: one line naming the address
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise SweepError(f"--address {self.address}: cannot join the Ray cluster ({first})") from None
        task = ray.remote(run_on_node).options(num_cpus=self.num_cpus_per_run, num_gpus=self.num_gpus_per_run or 0,
                                               max_retries=0)
        pending: dict[Any, RunJob] = {}
        try:
            pending.update({task.remote(job): job for job in jobs})
            print(f"decomarl sweep: {len(jobs)} run{'s' * (len(jobs) != 1)} sent to the Ray cluster at {self.address}",
                  flush=True)
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    yield self.result(ray, ref, pending.pop(ref))
        finally:
            for ref in pending:
                ray.cancel(ref)  # the task stops its run (SIGTERM, a checkpoint) on the way out
            ray.shutdown()

    @staticmethod
    def result(ray: Any, ref: Any, job: RunJob) -> RunResult:
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as e:
            if isinstance(e.cause, RunFailed):
                return e.cause.result
            first = (str(e.cause or e).strip().splitlines() or [""])[0]
            return failed_result(job, f"Ray task failed: {first}")
        except ray.exceptions.RayError as e:  # a worker or node died
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            return failed_result(job, f"Ray task lost: {first}")
