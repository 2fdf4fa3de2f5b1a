"""Shared setup for the bench scripts: a real QMIX/Pistonball Trainer with a filled buffer."""
from __future__ import annotations

import logging
from typing import Any


def make_experiment(threads: int = 1, n_episodes: int = 20, overrides: dict | None = None,
                    alg: str = "qmix", env: str = "pistonball") -> Any:
    from decomarl.config.loader import build_config
    from decomarl.config.view import FrozenConfig
    from decomarl.registry import load_components
    from decomarl.training.trainer import Trainer
    from decomarl.records.logging import Logger, console_logger

    ov = {"seed": 0, "use_tensorboard": False, "use_tqdm": False, "save_model": False, "torch_threads": threads}
    ov.update(overrides or {})
    cfg = build_config(alg, env, ov)
    load_components(cfg.get("plugins") or [])
    log = console_logger()
    log.setLevel(logging.WARNING)
    exp = Trainer(FrozenConfig(cfg), Logger(log, None, None), None)
    for _ in range(n_episodes):  # random-ish (ε = 1) episodes, mostly full length
        rec, _ = exp.runner.run(test_mode=False)
        exp.buffer.insert(rec)
    return exp


def full_length_batch(exp: Any, batch_size: int = 20):
    """A batch of ``batch_size`` episodes whose longest one has the full episode limit."""
    limit = exp.runner.info.episode_limit
    while True:
        b = exp.buffer.sample(batch_size)
        if b.max_t == limit:
            return b
