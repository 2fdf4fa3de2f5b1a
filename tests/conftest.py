"""Shared helpers for the DecoMARL test-suite.

* ``make_cfg(alg, env, **overrides)`` -> a validated ``FrozenConfig`` (dotted keys allowed).
* ``run_main(args, tmp_path)``      -> ``python src/main.py ...`` in a subprocess (cwd = tmp_path).
* ``train_in_process(cfg)``         -> ``train_run`` without Sacred; returns (result, logger).
* ``sacred_run_dirs(results)``      -> the run directories Sacred wrote under a results root.
"""
from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from collections import Counter
from typing import Any, Mapping

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAIN = os.path.join(ROOT, "src", "main.py")

# Keys that make in-process / subprocess runs quiet and small.
QUIET = {"use_tensorboard": False, "use_tqdm": False}


def _components():
    from decomarl.registry import load_components
    load_components()


def make_cfg(alg: str = "qmix", env: str = "pistonball", overrides: Mapping[str, Any] | None = None,
             **kw: Any):
    """``FrozenConfig`` of ``build_config(alg, env, overrides)`` (after loading the registries).
    Losses run eagerly (``compile: false``) unless the overrides set ``compile``: tests swap
    modules and hook tensors, and most build many short-lived learners (compiling is tested on
    its own in test_compiled_losses.py)."""
    from decomarl.config.loader import build_config
    from decomarl.config.view import FrozenConfig
    _components()
    ov = {"seed": 0, **dict(overrides or {}), **kw}
    cfg = build_config(alg, env, ov)
    if "compile" in cfg and "compile" not in ov:
        cfg["compile"] = False
    return FrozenConfig(cfg)


class RecordingLogger:
    """A ``decomarl.records.logging.Logger`` without Sacred/TensorBoard, console at WARNING."""

    def __new__(cls):
        from decomarl.records.logging import Logger, console_logger
        console = console_logger("decomarl.tests")
        console.setLevel(logging.WARNING)
        return Logger(console, None, None)


def train_in_process(cfg) -> tuple[dict, Any]:
    """``train_run(cfg)`` in this process; returns its result dict and the logger (``.recent``)."""
    from decomarl.training.trainer import train_run
    logger = RecordingLogger()
    result = train_run(cfg, logger, None)
    return result, logger


PISTONBALL_TEST_SEEDS = range(1_000_000, 1_000_025)  # default.yaml's test_seed, test_nepisode 25


def fixed_policy_return(policy, n_pistons: int, rollouts: int = 1, seed: int = 0) -> float:
    """Mean return of ``policy(rng) -> actions`` on discrete Pistonball's test seeds (-0.25 per step)."""
    import numpy as np
    from decomarl.envs.pistonball import PistonballEnv

    env = PistonballEnv(n_pistons=n_pistons, time_penalty=-0.25, max_cycles=125)
    rng, returns = np.random.default_rng(seed), []
    for s in PISTONBALL_TEST_SEEDS:
        for _ in range(rollouts):
            env.reset(seed=s)
            total, done = 0.0, False
            while not done:
                r, term, trunc, _ = env.step(policy(rng))
                total, done = total + r, term or trunc
            returns.append(total)
    env.close()
    return float(np.mean(returns))


def random_pistonball_return(n_pistons: int, rollouts: int = 2, seed: int = 0) -> float:
    """Mean return of uniformly random actions (the random baseline of the learning tests)."""
    return fixed_policy_return(lambda rng: rng.integers(0, 2, n_pistons), n_pistons, rollouts, seed)


def _env(env: Mapping[str, str] | None) -> dict[str, str]:
    full_env = dict(os.environ)
    full_env.update(env or {})
    return full_env


def run_main(args: list[str], cwd: str, env: Mapping[str, str] | None = None,
             timeout: float = 600) -> subprocess.CompletedProcess:
    """``python src/main.py *args`` with ``cwd`` as working directory."""
    return subprocess.run([sys.executable, MAIN, *args], cwd=cwd, env=_env(env), capture_output=True,
                          text=True, timeout=timeout)


def start_main(args: list[str], cwd: str, env: Mapping[str, str] | None = None) -> subprocess.Popen:
    """As ``run_main`` but returns the running ``Popen`` (stdout/stderr piped, text)."""
    return subprocess.Popen([sys.executable, MAIN, *args], cwd=cwd, env=_env(env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def sacred_run_dirs(results_root: str) -> list[str]:
    """Sacred run dirs (``<root>/sacred/<env>/<alg>/<id>``), oldest id first."""
    out = []
    base = os.path.join(results_root, "sacred")
    for dirpath, dirnames, filenames in os.walk(base):
        if "run.json" in filenames:
            out.append(dirpath)
    return sorted(out, key=lambda p: (os.path.dirname(p), int(os.path.basename(p))))


def read_metrics(run_dir: str) -> dict[str, dict[str, list]]:
    with open(os.path.join(run_dir, "metrics.json")) as f:
        return json.load(f)


def read_run(run_dir: str) -> dict:
    with open(os.path.join(run_dir, "run.json")) as f:
        return json.load(f)


def assert_completed(proc: subprocess.CompletedProcess, run_dir: str | None = None) -> None:
    msg = f"rc={proc.returncode}\nstderr tail:\n{proc.stderr[-3000:]}"
    assert proc.returncode == 0, msg
    if run_dir is not None:
        assert read_run(run_dir)["status"] == "COMPLETED", msg


# --------------------------------------------------------------------------- shards
def pytest_addoption(parser) -> None:
    parser.addoption("--shard", default=None, metavar="K/N",
                     help="run only the test files of shard K of N (whole files, balanced by their number of tests); "
                          "tests/parallel_tier.py runs the N shards side by side")


def _shard(config) -> tuple[int, int] | None:
    spec = config.getoption("--shard")
    if spec is None:
        return None
    try:
        k, n = (int(x) for x in spec.split("/"))
    except ValueError:
        k = n = 0
    if not 1 <= k <= n:
        raise pytest.UsageError(f"--shard {spec!r}: expected K/N with 1 <= K <= N")
    return k, n


def pytest_configure(config) -> None:
    _shard(config)


@pytest.hookimpl(trylast=True)  # after -m / -k have deselected theirs
def pytest_collection_modifyitems(config, items) -> None:
    shard = _shard(config)
    if shard is None:
        return
    k, n = shard
    files = [item.nodeid.split("::")[0] for item in items]
    counts = Counter(files)
    load, owner = [0] * n, {}
    for f in sorted(counts, key=lambda f: (-counts[f], f)):  # largest files first, each to the lightest shard
        owner[f] = load.index(min(load))
        load[owner[f]] += counts[f]
    keep = [owner[f] == k - 1 for f in files]
    config.hook.pytest_deselected(items=[item for item, kept in zip(items, keep) if not kept])
    items[:] = [item for item, kept in zip(items, keep) if kept]
