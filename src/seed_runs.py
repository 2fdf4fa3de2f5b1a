"""``seeds: [...]``: one Sacred run per seed, all trained by one loop in this process.

Each seed's Sacred run (its own run dir, observers, config with ``seed: <s>``) runs in a thread
of its own; its main function hands its config, logger and run dir to the ``SeedHub`` and waits.
The main thread builds every seed's ``Experiment`` once all have arrived and trains them
together (``replicas.Replicas``); each run then ends with its own result or error, so each run
dir is what ``seed=<s>`` alone would have written.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from .errors import RunError, RunInterrupted
from .replicas import GlobalGenerators, Replicas


@dataclass
class Seat:
    """What one seed's run handed over, and what it gets back."""

    cfg: Any
    logger: Any
    run_dir: str | None
    outcome: Any = None
    done: threading.Event = field(default_factory=threading.Event)


class SeedHub:
    def __init__(self, seeds: Sequence[int]) -> None:
        self.seeds = [int(s) for s in seeds]
        self.seats: dict[int, Seat] = {}
        self.arrived = threading.Condition()
        self.aborted: BaseException | None = None

    # --- in each seed's thread ----------------------------------------------------------------
    def join(self, cfg: Any, logger: Any, run_dir: str | None) -> dict[str, float]:
        """A seed run's main function: wait for the shared loop, return this seed's result."""
        seat = Seat(cfg, logger, run_dir)
        with self.arrived:
            if self.aborted is not None:
                raise self.aborted
            self.seats[int(cfg.seed)] = seat
            self.arrived.notify_all()
        seat.done.wait()
        if isinstance(seat.outcome, BaseException):
            raise seat.outcome
        return seat.outcome

    # --- in the main thread --------------------------------------------------------------------
    def wait_for(self, seed: int, thread: threading.Thread) -> bool:
        """Until ``seed``'s run has joined (True) or its thread ended before it could (False)."""
        with self.arrived:
            while seed not in self.seats:
                if not thread.is_alive():
                    return False
                self.arrived.wait(0.2)
        return True

    def abort(self, err: BaseException) -> None:
        """End every run that has joined with ``err`` (an interrupt before training started)."""
        with self.arrived:
            self.aborted = err
            for seat in self.seats.values():
                if seat.outcome is None:
                    seat.outcome = err
                seat.done.set()

    def serve(self, build: Callable[[Any, Any, str | None], Any]) -> None:
        """Build each joined seed's experiment (``build(cfg, logger, run_dir)``) in seed order,
        train them together and hand each run its outcome. An interrupt or error that ends the
        loop itself ends every run still waiting."""
        seats = [self.seats[s] for s in self.seeds if s in self.seats]
        experiments, streams, members = [], [], []
        try:
            for seat in seats:
                try:
                    experiments.append(build(seat.cfg, seat.logger, seat.run_dir))
                except RunInterrupted:  # SIGTERM while building: every run ends with it
                    raise
                except Exception as err:  # noqa: BLE001 - this seed's run records it; the others go on
                    seat.outcome = err
                    continue
                streams.append(GlobalGenerators())  # right after its own set_seed and construction
                members.append(seat)
            for seat, outcome in zip(members, Replicas(experiments, streams).train()):
                seat.outcome = outcome
        except BaseException as err:
            for seat in seats:
                if seat.outcome is None:
                    seat.outcome = err
            raise
        finally:
            for e in experiments:
                e.close()
            for seat in seats:
                if seat.outcome is None:
                    seat.outcome = RunError("seeds: the shared training loop ended without a result for this seed")
                seat.done.set()
