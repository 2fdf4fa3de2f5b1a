"""``env_step_timeout`` bounds answered calls only: a worker's start (a spawned process importing
torch and building its env, seconds on a loaded machine) has its own generous limit."""
from __future__ import annotations

import time

import pytest

from decomarl.runners.vec_env import EnvWorkerError

from conftest import make_cfg


@pytest.fixture(scope="module")
def cfg():
    return make_cfg("jad3", "pistonball_continuous", {"env_args.n_pistons": 3})


def test_a_short_step_timeout_does_not_count_the_start(cfg):
    from decomarl.runners.vec_env import SubprocVecEnv
    vec = SubprocVecEnv(cfg.to_dict(), 2, cfg.plugins, step_timeout=0.5)
    try:
        t0 = time.monotonic()
        vec.reset([0, 1], [0, 1])  # the start is far longer than 0.5 s
        assert time.monotonic() - t0 > 0.5
        vec.step([0, 1], [[0.0] * 3, [0.0] * 3])
    finally:
        vec.close()


def test_a_worker_that_does_not_start_in_time_is_named(cfg):
    from decomarl.runners.vec_env import SubprocVecEnv
    vec = SubprocVecEnv(cfg.to_dict(), 1, cfg.plugins, step_timeout=600, start_timeout=0.01)
    pid = vec.procs[0].pid
    try:
        with pytest.raises(EnvWorkerError, match=rf"^env worker 0 \(pid {pid}\) did not start within 0.01 s "
                                                 r"\(building its env\); stopped$"):
            vec.reset([0], [0])
    finally:
        vec.close()
