"""The training loop of one run (``Trainer``): build the components from the config, then
collect a round → the round's updates → test / log / checkpoint when due, until ``t_max``. Every
piece of its state (counters, the open log window, updates still owed to the round) lives in
``LoopState`` and goes into the checkpoint with the learner, buffer, runner and every random
generator, so a run resumed from any checkpoint continues exactly as the uninterrupted run.
A non-finite training statistic stops the run at once (``NonFiniteError``); SIGTERM / SIGINT
save a checkpoint at the next safe point and end the run as INTERRUPTED (``RunInterrupted``).
"""
from __future__ import annotations

import logging
import math
import random
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from ..errors import CheckpointError, NonFiniteError, RunInterrupted
from ..registry import buffers, controllers, learners, runners
from .checkpoint import (check_fits, check_meta, generators, global_rng_state, load_checkpoint,
                               run_meta, save_checkpoint, set_global_rng_state)
from ..utils.allocator import keep_freed_memory
from ..utils.device import device_of
from ..records.logging import Logger, mean_stats
from ..records.sacred_files import trim_metrics
from .signals import stop_signals_to
from .transfer import transfer_weights


def set_seed(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


@dataclass
class LoopState:
    """What the training loop carries between rounds (checkpointed)."""

    last_test: int = 0
    last_log: int = 0
    last_save: int = 0
    best_test: float = -math.inf
    returns: list[float] = field(default_factory=list)  # training returns of the open log window
    update_stats: list[dict[str, float]] = field(default_factory=list)
    new_data: int = 0  # samples collected in the open log window
    window_env: int = 0  # t_env and update count where the open log window began
    window_updates: int = 0
    pending_updates: int = 0  # updates still owed to the round just collected
    owed_updates: int = 0  # update_schedule=episode: updates earned since the last episode ended
    n_updates: int = 0
    test_stats: dict[str, float] = field(default_factory=dict)  # the stats of the test at last_test


class Trainer:
    """Everything one run owns; ``train()`` is the main loop."""

    def __init__(self, cfg: Any, logger: Logger, run_dir: str | None) -> None:
        self.cfg, self.logger, self.run_dir = cfg, logger, run_dir
        self.console: logging.Logger = logger.console
        torch.set_num_threads(int(cfg.torch_threads))
        if cfg.keep_freed_memory:
            keep_freed_memory()
        set_seed(int(cfg.seed))
        self.runner = runners.get(cfg.runner)(cfg)
        self.info = self.runner.info
        self.mac = controllers.get(cfg.mac)(self.info, cfg)
        self.runner.setup(self.mac)
        self.learner = learners.get(cfg.learner)(self.mac, self.info, cfg)
        self.buffer = buffers.get(self.learner.buffer)(self.info, int(cfg.buffer_size), seed=int(cfg.seed),
                                                       obs_dim=getattr(self.mac, "input_dim", None),
                                                       device=device_of(cfg))
        self.loop = LoopState()
        self.stop_signal: int | None = None
        self.last_checkpoint: str | None = None

    @property
    def n_updates(self) -> int:
        return self.loop.n_updates

    # --- checkpoints -------------------------------------------------------------------
    def generators(self) -> dict[str, torch.Generator]:
        """The run's own random generators: exploration, learner noise, replay sampling."""
        return generators(self.mac, self.learner, self.buffer)

    def save(self) -> None:
        if self.run_dir is None:
            return
        state = {"meta": run_meta(self.cfg, self.info), "episodes": self.runner.episodes,
                 "n_updates": self.n_updates, "learner": self.learner.state_dict(),
                 "runner": self.runner.state_dict(), "loop": asdict(self.loop), "rng": global_rng_state(),
                 "generators": {k: g.get_state() for k, g in self.generators().items()}}
        if self.cfg.save_buffer:
            state["buffer"] = self.buffer.state_dict()
        self.last_checkpoint = save_checkpoint(self.run_dir, self.runner.t_env, state)
        self.console.info(f"saved checkpoint {self.last_checkpoint}")
        self.logger.flush()

    def load(self, source: str, load_step: int, resume: bool) -> None:
        """Load the learner from ``source`` (a run dir or checkpoint); ``resume``: also everything
        else (see module doc)."""
        path, ckpt = load_checkpoint(source, load_step, warn=self.console.warning)
        check_meta(path, ckpt, run_meta(self.cfg, self.info))
        check_fits(path, ckpt["learner"], self.learner.state_dict())
        try:
            self.learner.load_state_dict(ckpt["learner"])
        except (KeyError, RuntimeError, ValueError) as e:
            raise CheckpointError(f"{path}: does not fit this learner ({str(e).splitlines()[0]})") from None
        self.runner.t_env, self.runner.episodes = int(ckpt["t_env"]), int(ckpt["episodes"])
        self.loop.n_updates = int(ckpt["n_updates"])
        self.console.info(f"loaded checkpoint {path} (t_env {self.runner.t_env})")
        if resume:
            self.restore(path, ckpt)

    def restore(self, path: str, ckpt: dict[str, Any]) -> None:
        """Buffer, runner (env generators), loop state and every generator, for an exact resume."""
        missing = [k for k in ("runner", "loop", "rng", "generators", "buffer") if k not in ckpt]
        if any(s is None for s in ckpt.get("runner", {}).get("env_rng", [])):
            missing.append("env generator state (the env defines no rng_state())")
        if "runner" in ckpt:
            self.runner.load_state_dict(ckpt["runner"])
        if "loop" in ckpt:
            self.loop = LoopState(**ckpt["loop"])
        else:
            self.loop.last_test = self.loop.last_log = self.loop.last_save = self.runner.t_env
        if "buffer" in ckpt:
            self.buffer.load_state_dict(ckpt["buffer"])
        if "rng" in ckpt:
            set_global_rng_state(ckpt["rng"])
        for name, g in self.generators().items():
            if name in ckpt.get("generators", {}):
                g.set_state(ckpt["generators"][name])
        if missing:
            self.console.warning(f"{path}: has no {', '.join(missing)} (save_buffer=False or an older checkpoint): "
                                 f"training continues, but not bit-exactly as the uninterrupted run would")

    # --- evaluation ------------------------------------------------------------------------
    def test(self) -> dict[str, float]:
        stats = self.runner.run_tests()
        for k, v in stats.items():
            self.logger.log_stat(k, v, self.runner.t_env)
        self.loop.best_test = max(self.loop.best_test, stats["test_return_mean"])
        self.loop.test_stats = dict(stats)
        self.logger.flush()
        return stats

    # --- signals -----------------------------------------------------------------------------
    def _on_signal(self, signum: int, frame: Any) -> None:  # noqa: ARG002 - signal handler signature
        if self.stop_signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt  # a second Ctrl-C: stop now, without a checkpoint
        self.stop_signal = signum

    def stop_if_signalled(self) -> None:
        """At a safe point: after a SIGTERM / SIGINT, save a checkpoint and end the run."""
        if self.stop_signal is None:
            return
        if self.cfg.save_model:
            self.save()
        name = signal.Signals(self.stop_signal).name
        where = f"checkpoint {self.last_checkpoint}" if self.last_checkpoint else "no checkpoint (save_model=False)"
        msg = f"stopped by {name} at t_env {self.runner.t_env}; {where}"
        self.console.warning(msg)
        raise RunInterrupted(msg, self.stop_signal)

    # --- training ----------------------------------------------------------------------------
    def train(self) -> dict[str, float]:
        """Resume, load or transfer as the config says; then collect a round, do the updates it
        earns, test / log / checkpoint when due, until ``t_max``; the final test is the result."""
        stats = self.start()
        if self.cfg.evaluate:
            return stats
        with stop_signals_to(self._on_signal):
            self.begin()
            if self.loop.pending_updates:  # resumed from a checkpoint taken between two updates of a round
                self.update_round()
                self.after_round()
            while self.runner.t_env < self.cfg.t_max:
                self.stop_if_signalled()
                self.collect_round()
                self.update_round()
                self.after_round()
            return self.end()

    def start(self) -> dict[str, float]:
        """Resume, load a checkpoint or transfer weights, as the config says; with ``evaluate``
        also run the test and return its stats (else ``{}``)."""
        cfg = self.cfg
        if cfg.resume:  # continue this run's own record from its latest checkpoint
            self.load(cfg.resume, 0, resume=True)
            if self.run_dir:
                dropped = trim_metrics(self.run_dir, self.runner.t_env)
                if dropped:
                    self.console.info(f"dropped {dropped} metric points logged after t_env {self.runner.t_env}")
        elif cfg.checkpoint_path:
            self.load(cfg.checkpoint_path, int(cfg.load_step), resume=not cfg.evaluate)
        elif cfg.transfer_from:  # agent weights of a run with any agent count; the rest stays fresh
            self.console.info(transfer_weights(self.learner, cfg, self.info, warn=self.console.warning))
        if not cfg.evaluate:
            return {}
        stats = self.test()
        self.logger.print_recent(self.runner.t_env)
        return stats

    def begin(self) -> None:
        """Start the clock, test the initial policy (a fresh run) and open the progress bar."""
        cfg, runner, loop = self.cfg, self.runner, self.loop
        self.t_start, self.t0_env, self.t0_upd = time.time(), runner.t_env, self.n_updates
        self.window_start = self.t_start
        if not (cfg.checkpoint_path or cfg.resume):
            loop.last_test = loop.last_log = loop.last_save = loop.window_env = runner.t_env
            self.test()
        self.bar = tqdm(total=int(cfg.t_max), initial=runner.t_env, disable=not cfg.use_tqdm, file=sys.stderr,
                        mininterval=5.0, unit="step", dynamic_ncols=False, ncols=80)

    def collect_round(self) -> None:
        """One round of the runner into the buffer; the updates it earns become pending."""
        runner, loop = self.runner, self.loop
        t_before = runner.t_env
        data, rets = runner.run(test_mode=False)
        loop.returns += rets
        self.buffer.insert(data)
        loop.new_data += runner.t_env - t_before
        loop.pending_updates = self.updates_earned(data.n_samples, ended=bool(rets),
                                                   n_terminated=int(np.sum(data.terminated)))

    def update_round(self) -> None:
        """The round's updates, one batch each, while the buffer can serve a batch (a signal
        stops between two of them: the checkpoint keeps how many the round still owes)."""
        loop, batch_size = self.loop, int(self.cfg.batch_size)
        while loop.pending_updates > 0:
            self.stop_if_signalled()
            if not self.buffer.can_sample(batch_size):
                loop.pending_updates = 0
                break
            self.record_update(self.learner.train(self.buffer.sample(batch_size), self.runner.t_env))

    def record_update(self, stats: dict[str, float]) -> None:
        """Count an update done and keep its stats; a non-finite one stops the run."""
        loop = self.loop
        loop.n_updates += 1
        loop.pending_updates -= 1
        check_finite(stats, self.runner.t_env, loop.n_updates, self.last_checkpoint)
        loop.update_stats.append(stats)

    def end(self) -> dict[str, float]:
        """The final test and checkpoint; the run's result."""
        self.bar.close()
        tested = self.loop.test_stats and self.loop.last_test == self.runner.t_env  # one point per step
        final = dict(self.loop.test_stats) if tested else self.test()
        if self.cfg.save_model:
            self.save()
        wall = time.time() - self.t_start
        runner, loop = self.runner, self.loop
        self.logger.print_recent(runner.t_env)
        self.console.info(f"finished: {runner.t_env - self.t0_env} env steps, {self.n_updates - self.t0_upd} updates "
                          f"in {wall:.1f} s; best test return {loop.best_test:.2f}")
        return {**final, "best_test_return_mean": loop.best_test, "wall_clock_s": wall, "t_env": runner.t_env}

    def updates_earned(self, n_samples: int, ended: bool, n_terminated: int = 0) -> int:
        """Updates to do after a round of ``n_samples`` new samples (episodes or transitions): one
        per sample (or ``updates_per_round``), plus one per episode of the round that terminated
        (``n_terminated``) with ``extra_update_on_termination``; with ``update_schedule: episode``
        they are saved up and done when an episode ends (the thesis's code); none before
        ``learning_starts``."""
        cfg, loop = self.cfg, self.loop
        n = int(cfg.updates_per_round) or n_samples + n_terminated * bool(cfg.extra_update_on_termination)
        if cfg.update_schedule == "episode":
            loop.owed_updates += n
            n, loop.owed_updates = (loop.owed_updates, 0) if ended else (0, loop.owed_updates)
        return 0 if self.runner.t_env < cfg.learning_starts else n

    def after_round(self) -> None:
        """After a round's updates: a test, a log line and a checkpoint when each is due."""
        cfg, loop, t = self.cfg, self.loop, self.runner.t_env
        if t - loop.last_test >= cfg.test_interval:
            loop.last_test = t
            self.test()
        if t - loop.last_log >= cfg.log_interval:
            loop.last_log = t
            self.log_window()
        if cfg.save_model and t - loop.last_save >= cfg.save_model_interval:
            loop.last_save = t
            self.save()
        self.bar.update(min(t, int(cfg.t_max)) - self.bar.n)

    def log_window(self) -> None:
        """Log the stats of one log interval: returns, exploration, learner stats and rates."""
        loop, now, t = self.loop, time.time(), self.runner.t_env
        self.logger.log_stat("episode", self.runner.episodes, t)
        if loop.returns:
            self.logger.log_stat("return_mean", float(np.mean(loop.returns)), t)
        for k, v in self.mac.exploration(t).items():
            self.logger.log_stat(k, v, t)
        for k, v in mean_stats(loop.update_stats).items():
            self.logger.log_stat(k, v, t)
        self.logger.log_stat("env_steps_per_s", (t - loop.window_env) / max(now - self.window_start, 1e-9), t)
        self.logger.log_stat("updates_per_s", (self.n_updates - loop.window_updates) / max(now - self.window_start, 1e-9), t)
        self.logger.log_stat("update_to_data", (self.n_updates - loop.window_updates) / max(loop.new_data, 1), t)
        self.logger.print_recent(t)
        self.logger.flush()
        self.window_start, loop.window_env, loop.window_updates = now, t, self.n_updates
        loop.returns, loop.update_stats, loop.new_data = [], [], 0

    def close(self) -> None:
        self.runner.close()
        self.logger.close()


def check_finite(stats: dict[str, float], t_env: int, update: int, last_checkpoint: str | None) -> None:
    """Raise ``NonFiniteError`` naming the first NaN/inf statistic of an update (loss, gradient
    norm, Q value): the weights it produced are never checkpointed."""
    for k, v in stats.items():
        if not math.isfinite(v):
            kept = f"last checkpoint {last_checkpoint}" if last_checkpoint else "no checkpoint written yet"
            raise NonFiniteError(f"non-finite {k} ({v}) at t_env {t_env}, update {update}; run stopped, "
                                 f"{kept} (try a lower lr or grad_norm_clip)")


def train_run(cfg: Any, logger: Logger, run_dir: str | None) -> dict[str, float]:
    """Build the run's ``Trainer``, train it and close its envs and logs."""
    trainer = Trainer(cfg, logger, run_dir)
    try:
        return trainer.train()
    finally:
        trainer.close()
