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


def main_py_wall(config: str, env_config: str, overrides: list[str], out: str, cores: str = "all") -> float:
    """Wall-clock seconds of one ``python src/main.py`` command (start-up, training, tests), its
    run dirs under ``out``, no checkpoints, events or progress bar; ``cores``: a CPU list for
    ``taskset`` or ``all``. Exits with the command's stderr tail if it fails."""
    import os
    import subprocess
    import sys
    import time
    from pathlib import Path
    main_py = Path(__file__).resolve().parents[1] / "src" / "main.py"
    cmd = [sys.executable, str(main_py), f"--config={config}", f"--env-config={env_config}", "with", *overrides,
           "use_tqdm=False", "use_tensorboard=False", "save_model=False", f"local_results_path={out}"]
    if cores != "all":
        cmd = ["taskset", "-c", cores, *cmd]
    t = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    wall = time.perf_counter() - t
    if proc.returncode:
        sys.exit(f"command failed (rc {proc.returncode}): {' '.join(cmd)}\n{proc.stderr[-2000:]}")
    return wall
