"""Several seeds of one config trained side by side in one process (``seeds: [...]``).

Each seed is an ordinary ``Experiment`` (its own runner, envs, controller, learner, buffer,
schedules, generators, checkpoints and Sacred run), built in turn from its own seed, so its
initial weights are those of the single run. The loop runs every replica up to its next update
(``Experiment.advance``), then does the updates of all of them; a replica that reaches ``t_max``
ends, the others go on. Python's, numpy's and torch's global generators are swapped per replica
around everything it does, so the replicas never draw from each other's streams and each one
replays exactly the run ``seed=<s>`` would have made.

The updates run one replica after another (``learner.train``), or, with ``replica_update: joint``
(``auto`` on a GPU), as one computation where the learner class defines ``train_replicas(learners,
batches, t_envs) -> list[stats]`` (the actor-critic learners: ``learners/replicated.py``); it is
called with every replica whose update is due, two or more.
"""
from __future__ import annotations

import random
from contextlib import contextmanager
from typing import Any, Iterator, Sequence

import numpy as np
import torch

from .errors import RunInterrupted
from .utils.device import device_of
from .utils.signals import stop_signals_to


def joint_updates(cfg: Any) -> bool:
    """``replica_update``: ``joint``, ``each``, or ``auto`` (joint on a GPU only)."""
    mode = cfg.replica_update
    return mode == "joint" or (mode == "auto" and device_of(cfg).type != "cpu")


class GlobalGenerators:
    """A saved copy of the process-wide generators (Python, numpy, torch) for one replica."""

    def __init__(self) -> None:
        self.save()

    def save(self) -> None:
        self.python, self.numpy, self.torch = random.getstate(), np.random.get_state(), torch.get_rng_state()

    def load(self) -> None:
        random.setstate(self.python)
        np.random.set_state(self.numpy)
        torch.set_rng_state(self.torch)


class Replicas:
    """Train ``experiments`` (built in order, each right after seeding its own generators) side by
    side; ``train()`` returns, per replica, its result dict or the exception that ended it."""

    def __init__(self, experiments: Sequence[Any], streams: Sequence[GlobalGenerators]) -> None:
        self.experiments, self.streams = list(experiments), list(streams)
        self.swap = len(self.experiments) > 1
        self.joint = bool(self.experiments) and joint_updates(self.experiments[0].cfg)

    @contextmanager
    def own_streams(self, i: int) -> Iterator[None]:
        """Replica ``i``'s global generators in place while the block runs."""
        if not self.swap:
            yield
            return
        self.streams[i].load()
        try:
            yield
        finally:
            self.streams[i].save()

    def _on_signal(self, signum: int, frame: Any) -> None:
        for e in self.experiments:
            e._on_signal(signum, frame)

    def train(self) -> list[Any]:
        with stop_signals_to(self._on_signal):
            return self._train()

    def _train(self) -> list[Any]:
        outcome: dict[int, Any] = {}
        active = []
        for i, e in enumerate(self.experiments):
            if self._guard(i, outcome, lambda: (e.start(), e.begin())):
                active.append(i)
        while active:
            due = [i for i in active if self._guard(i, outcome, self.experiments[i].advance) is True]
            for i in active:
                if i not in due and i not in outcome:
                    self._guard(i, outcome, self.experiments[i].end, result=True)
            stats = self.update(due, outcome)
            for i in due:
                if i not in outcome:
                    self._guard(i, outcome, lambda i=i: self.experiments[i].record_update(stats[i]))
            active = [i for i in due if i not in outcome]
        return [outcome[i] for i in range(len(self.experiments))]

    def _guard(self, i: int, outcome: dict[int, Any], step: Any, result: bool = False) -> Any:
        """``step()`` in replica ``i``'s streams; an exception (or, with ``result``, the return
        value) becomes the replica's outcome, and ends it."""
        try:
            with self.own_streams(i):
                value = step()
        except (Exception, RunInterrupted) as err:  # noqa: BLE001 - the replica's run records it
            outcome[i] = err
            return err
        if result:
            outcome[i] = value
        return value

    def update(self, due: list[int], outcome: dict[int, Any]) -> dict[int, dict[str, float]]:
        """One update of every replica in ``due``: their stats by replica."""
        exps = [self.experiments[i] for i in due]
        together = getattr(type(exps[0].learner), "train_replicas", None) if self.joint and exps else None
        if together is not None and len(exps) > 1:
            batches = {}
            for i in due:
                self._guard(i, outcome, lambda i=i: batches.__setitem__(i, self.experiments[i].next_batch()))
            ok = [i for i in due if i in batches]
            try:
                stats = together([self.experiments[i].learner for i in ok], [batches[i] for i in ok],
                                 [self.experiments[i].runner.t_env for i in ok])
            except Exception as err:  # noqa: BLE001 - ends every replica in the joint update
                for i in ok:
                    outcome[i] = err
                return {}
            return dict(zip(ok, stats))
        stats = {}
        for i in due:
            e = self.experiments[i]
            self._guard(i, outcome, lambda e=e, i=i: stats.__setitem__(i, e.learner.train(e.next_batch(),
                                                                                          e.runner.t_env)))
        return stats
