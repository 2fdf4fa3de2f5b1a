"""``--backend local``: the runs on this machine, at most ``--parallel`` at once."""
from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass

from .job import RunJob, RunResult, outcome
from .runs import RunSpec


@dataclass
class LocalBackend:
    parallel: int = 1

    name = "local"

    def job(self, run: RunSpec, log: str) -> RunJob:
        return RunJob(run, log, log + ".run_dir")

    def run(self, jobs: list[RunJob]) -> Iterator[RunResult]:
        """Each job in a thread (its run is a subprocess); results as the runs end. On Ctrl-C the
        runs not started are dropped and the running ones stopped with a checkpoint."""
        pool = ThreadPoolExecutor(max_workers=max(1, self.parallel))
        futures: dict[Future, RunJob] = {pool.submit(job): job for job in jobs}
        try:
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield outcome(futures[fut], fut.result)
        finally:
            for fut in futures:
                fut.cancel()
            for job in jobs:
                job.stop()
            pool.shutdown(wait=True)
