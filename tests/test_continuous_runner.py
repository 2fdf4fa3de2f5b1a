"""The parallel runner with env worker processes (batch_size_run = 2).

One episode per env per round, in lockstep; t_env advances by the transitions collected; a
worker that dies or raises ends the run with ``EnvWorkerError`` within seconds, never a hang;
MaMuJoCo Swimmer envs are built in parallel worker processes, and with ``env_processes: false``
in the runner's own process, giving the same episodes.
"""
from __future__ import annotations

import contextlib
import re
import signal
import sys
import textwrap
import time
from collections import defaultdict

import numpy as np
import pytest
import torch

from decomarl.registry import controllers, load_components, runners
from decomarl.runners.vec_env import EnvWorkerError, SubprocVecEnv

from conftest import QUIET, make_cfg

DEADLINE_S = 60  # generous on a loaded machine; a hang would otherwise block the suite forever


@contextlib.contextmanager
def deadline(seconds: float):
    """Raise ``TimeoutError`` in this (main) thread if the block runs longer than ``seconds``."""
    def on_alarm(signum, frame):
        raise TimeoutError(f"still running after {seconds} s: the runner hangs")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def make_runner(alg_config: str = "jad3", env_config: str = "pistonball_continuous", **overrides):
    cfg = make_cfg(alg_config, env_config, {**QUIET, "batch_size_run": 2, "test_nepisode": 1, "seed": 5, **overrides})
    runner = runners.get(cfg.runner)(cfg)
    runner.setup(controllers.get(cfg.mac)(runner.info, cfg))
    return runner


def record_steps(runner):
    """Wrap ``runner.vec.step`` (parent side) to log which env ids were stepped and what came back."""
    log: list[tuple[list[int], list]] = []
    orig = runner.vec.step

    def step(ids, actions):
        out = orig(ids, actions)
        log.append(([int(i) for i in ids], out))
        return out

    runner.vec.step = step
    return log


@pytest.fixture(scope="module")
def pistonball_runner():
    with deadline(DEADLINE_S):
        runner = make_runner(**{"env_args.n_pistons": 3, "env_args.max_cycles": 20})
    yield runner
    with deadline(DEADLINE_S):
        runner.close()


def test_one_episode_per_env_per_round_and_t_env_counts_transitions(pistonball_runner):
    runner = pistonball_runner
    assert isinstance(runner.vec, SubprocVecEnv) and len(runner.vec.procs) == 2
    assert all(p.is_alive() for p in runner.vec.procs)
    log = record_steps(runner)
    t_total = 0
    for round_ in range(3):
        log.clear()
        t0, ep0 = runner.t_env, runner.episodes
        with deadline(DEADLINE_S):
            chunk, returns = runner.run()
        steps = defaultdict(int)
        rewards = defaultdict(float)
        ends = defaultdict(list)
        for ids, results in log:
            for i, (r, te, tr, obs, state) in zip(ids, results):
                assert not ends[i], f"env {i} stepped after its episode ended"
                steps[i] += 1
                rewards[i] += r
                if te or tr or steps[i] >= 20:
                    ends[i].append(steps[i])
        assert sorted(steps) == [0, 1], "both envs run an episode each round"
        assert all(len(ends[i]) == 1 for i in (0, 1)), "each env ends exactly one episode"
        assert all(1 <= steps[i] <= 20 for i in (0, 1))
        n = steps[0] + steps[1]
        assert chunk.n_samples == n == runner.t_env - t0
        assert runner.episodes == ep0 + 2
        assert len(returns) == 2
        assert returns == pytest.approx([rewards[0], rewards[1]])
        # lockstep: both envs are stepped together until the shorter episode ends
        assert [len(ids) for ids, _ in log[:min(steps.values())]] == [2] * min(steps.values())
        assert chunk.obs.shape == (n, 3, 4) and chunk.actions.shape == (n, 3, 1)
        assert chunk.state.shape == (n, 3) and chunk.reward.shape == (n,)
        assert chunk.terminated.sum() <= 2
        t_total += n
    assert runner.t_env == t_total


@pytest.mark.parametrize("worker, when", [(0, "before_round"), (1, "mid_episode")])
def test_killed_worker_raises_env_worker_error_not_a_hang(worker, when):
    with deadline(DEADLINE_S):
        runner = make_runner(**{"env_args.n_pistons": 5, "env_args.max_cycles": 50})
    try:
        if when == "before_round":
            runner.vec.procs[worker].kill()
            runner.vec.procs[worker].join(5)
        else:
            orig = runner.vec.step
            calls = []

            def step(ids, actions):
                calls.append(1)
                if len(calls) == 2:
                    runner.vec.procs[worker].kill()
                    runner.vec.procs[worker].join(5)
                return orig(ids, actions)

            runner.vec.step = step
        t0 = time.monotonic()
        with deadline(20), pytest.raises(EnvWorkerError, match=rf"env worker {worker} \(pid \d+\) died \(exit code -9\)"):
            runner.run()
        assert time.monotonic() - t0 < 10
    finally:
        with deadline(DEADLINE_S):
            runner.close()
    assert not any(p.is_alive() for p in runner.vec.procs)


PLUGIN = textwrap.dedent('''
    """Pistonballs whose step raises, or kills the process, inside the env worker."""
    import os

    from decomarl.envs.pistonball import PistonballEnv
    from decomarl.registry import envs


    @envs.register("jammed_pistonball")
    class JammedPistonball(PistonballEnv):
        @classmethod
        def from_args(cls, env_args):
            return cls(**env_args)

        def step(self, actions):
            raise RuntimeError("piston 2 jammed")


    @envs.register("dying_pistonball")
    class DyingPistonball(JammedPistonball):
        def step(self, actions):
            os._exit(3)  # the worker dies while it handles a step
''')
PLUGIN_MODULE = "decomarl_test_failing_envs"


@pytest.fixture(scope="module")
def failing_envs_plugin(tmp_path_factory):
    """A plugin module on sys.path (spawned workers inherit the parent's sys.path) with failing envs."""
    root = tmp_path_factory.mktemp("plugin")
    (root / f"{PLUGIN_MODULE}.py").write_text(PLUGIN)
    sys.path.insert(0, str(root))
    load_components([PLUGIN_MODULE])
    yield PLUGIN_MODULE
    sys.path.remove(str(root))


@pytest.mark.parametrize("env, pattern", [
    ("jammed_pistonball", r"^env worker 0 failed: RuntimeError: piston 2 jammed\n.*Traceback.*in step"),
    ("dying_pistonball", r"^env worker 0 \(pid \d+\) died \(exit code 3\)"),
])
def test_env_that_raises_or_dies_in_a_worker_gives_env_worker_error(failing_envs_plugin, env, pattern):
    with deadline(DEADLINE_S):
        runner = make_runner(**{"env": env, "plugins": [failing_envs_plugin], "env_args.n_pistons": 5})
    try:
        t0 = time.monotonic()
        with deadline(20), pytest.raises(EnvWorkerError) as err:
            runner.run()
        assert time.monotonic() - t0 < 10
        assert re.search(pattern, str(err.value), flags=re.S), str(err.value)
    finally:
        with deadline(DEADLINE_S):
            runner.close()


def test_env_construction_error_in_a_worker_is_reported():
    cfg = make_cfg("jad3", "pistonball_continuous", {"env_args.n_pistons": 3, "env_args.continuous": False})
    bad = cfg.to_dict()
    bad["env_args"]["n_actions"] = 5  # past the config check, as a plugin env's own check would be
    vec = SubprocVecEnv(bad, 1, cfg.plugins)
    try:
        with deadline(DEADLINE_S), pytest.raises(EnvWorkerError, match=r"env worker 0 failed: ValueError: env_args.n_actions"):
            vec.info()
    finally:
        with deadline(DEADLINE_S):
            vec.close()


def test_swimmer_builds_and_steps_in_two_workers():
    with deadline(DEADLINE_S):
        runner = make_runner("jad3", "swimmer", env_processes=True, **{"env_args.max_episode_steps": 25})
    try:
        info = runner.info
        assert (info.n_agents, info.n_actions, info.episode_limit) == (2, 2, 25)
        assert len(runner.vec.procs) == 2 and all(p.is_alive() for p in runner.vec.procs)
        log = record_steps(runner)
        with deadline(DEADLINE_S):
            chunk, returns = runner.run()
        # time-limit ends only: 25 steps in each env, none stored as terminal
        assert chunk.n_samples == 50 == runner.t_env
        assert chunk.terminated.tolist() == [0.0] * 50
        assert [ids for ids, _ in log] == [[0, 1]] * 25
        assert log[-1][1][0][2] and log[-1][1][1][2]  # both truncated at the last step
        assert chunk.obs.shape == (50, 2, info.obs_shape) and chunk.state.shape == (50, info.state_shape)
        assert np.isfinite(chunk.obs).all() and np.isfinite(chunk.reward).all()
        assert returns[0] != returns[1]  # two envs, seeded differently (seed, seed + 1)
        with deadline(DEADLINE_S):
            chunk2, _ = runner.run()
        assert chunk2.n_samples == 50 and runner.t_env == 100
    finally:
        with deadline(DEADLINE_S):
            runner.close()


def test_envs_in_this_process_give_the_episodes_of_worker_processes():
    """``env_processes: false`` steps the same envs one after another here: the same chunk,
    returns and t_env as in worker processes, and no workers."""
    out = {}
    for in_workers in (True, False):
        torch.manual_seed(0)
        with deadline(DEADLINE_S):
            runner = make_runner("jad3", "swimmer", env_processes=in_workers, **{"env_args.max_episode_steps": 25})
        try:
            assert isinstance(runner.vec, SubprocVecEnv) == in_workers
            assert len(runner.vec.procs if in_workers else runner.vec.envs) == 2
            torch.manual_seed(1)
            with deadline(DEADLINE_S):
                rounds = [runner.run() for _ in range(2)]
            out[in_workers] = (rounds, runner.t_env)
        finally:
            with deadline(DEADLINE_S):
                runner.close()
    (workers, t_w), (here, t_h) = out[True], out[False]
    assert t_w == t_h == 100
    for (cw, rw), (ch, rh) in zip(workers, here):
        assert rw == rh and rw[0] != rw[1]
        for field in ("obs", "state", "actions", "reward", "terminated", "next_obs", "next_state", "return_to_go"):
            np.testing.assert_array_equal(getattr(cw, field), getattr(ch, field), err_msg=field)
