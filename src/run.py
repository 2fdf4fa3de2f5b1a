"""The body of one experiment: build the components from the config, train, test, checkpoint."""
from __future__ import annotations

import logging
import random
import sys
import time
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from .registry import buffers, controllers, learners, runners
from .utils.checkpoint import find_checkpoint, load_checkpoint, save_checkpoint
from .utils.logging import Logger, mean_stats


def set_seed(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


class Experiment:
    """Everything one run owns; ``train()`` is the main loop."""

    def __init__(self, cfg: Any, logger: Logger, run_dir: str | None) -> None:
        self.cfg, self.logger, self.run_dir = cfg, logger, run_dir
        self.console: logging.Logger = logger.console
        torch.set_num_threads(int(cfg.torch_threads))
        set_seed(int(cfg.seed))
        self.runner = runners.get(cfg.runner)(cfg)
        self.info = self.runner.info
        self.mac = controllers.get(cfg.mac)(self.info, cfg)
        self.runner.setup(self.mac)
        self.learner = learners.get(cfg.learner)(self.mac, self.info, cfg)
        self.buffer = buffers.get(self.learner.buffer)(self.info, int(cfg.buffer_size), seed=int(cfg.seed),
                                                       obs_dim=getattr(self.mac, "input_dim", None))
        self.n_updates = 0
        self.best_test = -float("inf")

    # --- checkpoints -------------------------------------------------------------------
    def save(self) -> None:
        if self.run_dir is None:
            return
        path = save_checkpoint(self.run_dir, self.runner.t_env, self.learner,
                               {"episodes": self.runner.episodes, "n_updates": self.n_updates})
        self.console.info(f"saved checkpoint {path}")

    def load(self) -> None:
        path = find_checkpoint(self.cfg.checkpoint_path, int(self.cfg.load_step))
        ckpt = load_checkpoint(path)
        self.learner.load_state_dict(ckpt["learner"])
        self.runner.t_env, self.runner.episodes = int(ckpt["t_env"]), int(ckpt["episodes"])
        self.n_updates = int(ckpt["n_updates"])
        self.console.info(f"loaded checkpoint {path} (t_env {self.runner.t_env})")

    # --- evaluation ------------------------------------------------------------------------
    def test(self) -> dict[str, float]:
        stats = self.runner.run_tests()
        for k, v in stats.items():
            self.logger.log_stat(k, v, self.runner.t_env)
        self.best_test = max(self.best_test, stats["test_return_mean"])
        return stats

    # --- training ----------------------------------------------------------------------------
    def train(self) -> dict[str, float]:
        cfg, runner = self.cfg, self.runner
        if cfg.checkpoint_path:
            self.load()
        if cfg.evaluate:
            stats = self.test()
            self.logger.print_recent(runner.t_env)
            return stats

        last_test = last_log = last_save = runner.t_env
        returns: list[float] = []
        update_stats: list[dict[str, float]] = []
        new_data = 0
        t_start, t0_env, t0_upd = time.time(), runner.t_env, self.n_updates
        window = (t_start, runner.t_env, self.n_updates)  # start of the current log window
        self.test()
        bar = tqdm(total=int(cfg.t_max), initial=runner.t_env, disable=not cfg.use_tqdm, file=sys.stderr,
                   mininterval=5.0, unit="step", dynamic_ncols=False, ncols=80)
        while runner.t_env < cfg.t_max:
            t_before = runner.t_env
            data, rets = runner.run(test_mode=False)
            returns += rets
            self.buffer.insert(data)
            new_data += runner.t_env - t_before
            # default: one mini-batch per new sample (episode or transition), the thesis's rule
            for _ in range(int(cfg.updates_per_round) or data.n_samples):
                if not self.buffer.can_sample(int(cfg.batch_size)):
                    break
                update_stats.append(self.learner.train(self.buffer.sample(int(cfg.batch_size)), runner.t_env))
                self.n_updates += 1
            bar.update(min(runner.t_env, int(cfg.t_max)) - bar.n)

            if runner.t_env - last_test >= cfg.test_interval:
                last_test = runner.t_env
                self.test()
            if cfg.save_model and runner.t_env - last_save >= cfg.save_model_interval:
                last_save = runner.t_env
                self.save()
            if runner.t_env - last_log >= cfg.log_interval:
                last_log = runner.t_env
                self.log_window(returns, update_stats, new_data, window)
                window = (time.time(), runner.t_env, self.n_updates)
                returns, update_stats, new_data = [], [], 0
        bar.close()
        final = self.test()
        if cfg.save_model:
            self.save()
        wall = time.time() - t_start
        self.logger.print_recent(runner.t_env)
        self.console.info(f"finished: {runner.t_env - t0_env} env steps, {self.n_updates - t0_upd} updates "
                          f"in {wall:.1f} s; best test return {self.best_test:.2f}")
        return {**final, "best_test_return_mean": self.best_test, "wall_clock_s": wall, "t_env": runner.t_env}

    def log_window(self, returns: list[float], update_stats: list[dict[str, float]], new_data: int,
                   window: tuple[float, int, int]) -> None:
        """Log the stats of one log interval: returns, exploration, learner stats and rates."""
        (win_time, win_env, win_upd), now, t = window, time.time(), self.runner.t_env
        self.logger.log_stat("episode", self.runner.episodes, t)
        self.logger.log_stat("return_mean", float(np.mean(returns)), t)
        for k, v in self.mac.exploration(t).items():
            self.logger.log_stat(k, v, t)
        for k, v in mean_stats(update_stats).items():
            self.logger.log_stat(k, v, t)
        self.logger.log_stat("env_steps_per_s", (t - win_env) / (now - win_time), t)
        self.logger.log_stat("updates_per_s", (self.n_updates - win_upd) / (now - win_time), t)
        self.logger.log_stat("update_to_data", (self.n_updates - win_upd) / max(new_data, 1), t)
        self.logger.print_recent(t)

    def close(self) -> None:
        self.runner.close()
        self.logger.close()


def run_experiment(cfg: Any, logger: Logger, run_dir: str | None) -> dict[str, float]:
    exp = Experiment(cfg, logger, run_dir)
    try:
        return exp.train()
    finally:
        exp.close()
