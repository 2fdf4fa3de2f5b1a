"""Env worker processes (``SubprocVecEnv``) never hang a run and every failure names its worker.

Real workers on a 3-piston ``pistonball_continuous`` env. Building a worker (imports + env)
takes seconds on a loaded machine, so each vec env is built with a long ``step_timeout``, warmed
up, and only then given the short timeout a test is about.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from typing import Any

import numpy as np
import pytest

from conftest import ROOT, make_cfg

BUILD_TIMEOUT = 120.0  # the first answer includes building the env


@pytest.fixture(scope="module")
def cfg():
    return make_cfg("jad3", "pistonball_continuous", {"env_args.n_pistons": 3})


def _vec(cfg, n: int):
    from decomarl.runners.vec_env import SubprocVecEnv
    vec = SubprocVecEnv(cfg.to_dict(), n, cfg.plugins, step_timeout=BUILD_TIMEOUT)
    try:
        vec.reset(list(range(n)), list(range(n)))  # warm up: every worker built and answering
    except BaseException:
        vec.close()
        raise
    return vec


def _actions(k: int) -> np.ndarray:
    return np.zeros((k, 3, 1), dtype=np.float32)


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _cleanup(vec) -> None:
    """Close ``vec``; first make sure no worker stays stopped or alive whatever close did."""
    for p in vec.procs:
        _signal(p.pid, signal.SIGCONT)
    vec.close()
    for p in vec.procs:
        if p.is_alive():
            p.kill()
            p.join(2)


def _gone(pid: int) -> bool:
    """The process has exited (absent, or a zombie nobody reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_stopped_worker_times_out_and_close_returns(cfg):
    from decomarl.runners.vec_env import EnvWorkerError
    vec = _vec(cfg, 2)
    try:
        vec.step_timeout = 2.0
        pid = vec.procs[1].pid
        os.kill(pid, signal.SIGSTOP)
        t0 = time.monotonic()
        with pytest.raises(EnvWorkerError) as e:
            vec.step([0, 1], _actions(2))
        waited = time.monotonic() - t0
        msg = str(e.value)
        assert msg == (f"env worker 1 (pid {pid}) did not answer 'step' within 2 s (env_step_timeout); "
                       "stopped"), msg
        assert 1.9 <= waited < 6.0, waited
        assert not any(p.is_alive() for p in vec.procs), "the workers were not killed"
        t0 = time.monotonic()
        vec.close()
        assert time.monotonic() - t0 < 3.0
        with pytest.raises(EnvWorkerError, match="closed"):
            vec.step([0], _actions(1))
    finally:
        _cleanup(vec)


def test_close_kills_a_stopped_worker_and_is_idempotent(cfg):
    vec = _vec(cfg, 2)
    try:
        os.kill(vec.procs[0].pid, signal.SIGSTOP)
        t0 = time.monotonic()
        vec.close()  # must not raise
        assert time.monotonic() - t0 < 3.0
        assert not any(p.is_alive() for p in vec.procs)
        assert vec.procs[0].exitcode == -signal.SIGKILL  # stopped: killed after the grace
        assert vec.procs[1].exitcode == 0  # healthy: closed by its 'close' command
        t0 = time.monotonic()
        vec.close()
        vec.close()
        assert time.monotonic() - t0 < 0.5
    finally:
        _cleanup(vec)


def test_killed_workers_are_named_died_and_workers_outlive_signals_not_their_parent(cfg):
    """SIGINT and SIGTERM do not end a worker. Three ways a SIGKILLed worker is noticed, each an
    EnvWorkerError '... died (exit code -9)', never a bare ConnectionResetError, BrokenPipeError or
    EOFError. A worker whose parent end of the pipe closes (what a dead parent leaves) exits."""
    from decomarl.runners.vec_env import EnvWorkerError
    vec = _vec(cfg, 4)
    try:
        for p in vec.procs:
            os.kill(p.pid, signal.SIGINT)
            os.kill(p.pid, signal.SIGTERM)
        time.sleep(0.3)
        assert len(vec.step([0, 1, 2, 3], _actions(4))) == 4  # all still answering
        assert all(p.is_alive() for p in vec.procs)

        def expect_died(i: int, call: Any) -> None:
            pid = vec.procs[i].pid
            with pytest.raises(EnvWorkerError) as e:
                call()
            assert str(e.value) == f"env worker {i} (pid {pid}) died (exit code -9)", str(e.value)

        # 0: killed, stepped at once (the send may land before or after the death)
        os.kill(vec.procs[0].pid, signal.SIGKILL)
        expect_died(0, lambda: vec.step([0], _actions(1)))
        # 1: killed and reaped before the command is sent
        os.kill(vec.procs[1].pid, signal.SIGKILL)
        vec.procs[1].join(5)
        expect_died(1, lambda: vec.step([1], _actions(1)))
        # 2: dies while the parent waits, its command unread: the parent's recv gets ECONNRESET
        os.kill(vec.procs[2].pid, signal.SIGSTOP)
        errors: list[BaseException] = []

        def step2() -> None:
            try:
                vec.step([2], _actions(1))
            except BaseException as err:  # noqa: BLE001 - checked below
                errors.append(err)

        t = threading.Thread(target=step2)
        t.start()
        time.sleep(0.5)
        pid2 = vec.procs[2].pid
        os.kill(pid2, signal.SIGKILL)
        t.join(10)
        assert not t.is_alive(), "step did not notice the death"
        assert len(errors) == 1 and isinstance(errors[0], EnvWorkerError), errors
        assert str(errors[0]) == f"env worker 2 (pid {pid2}) died (exit code -9)", str(errors[0])
        # 3: the parent's end of its pipe closes, as when the parent dies: the worker exits by itself
        vec.remotes[3].close()
        vec.procs[3].join(20)
        assert vec.procs[3].exitcode == 0, "the worker did not exit when its parent's pipe closed"
    finally:
        _cleanup(vec)


def _episode_obs(vec, n: int, steps: int = 5) -> list[list[np.ndarray]]:
    """Per env: the observations of a reset(seed=None) and up to ``steps`` fixed-action steps."""
    obs = [[o] for o, _ in vec.reset(list(range(n)), [None] * n)]
    active = list(range(n))
    for _ in range(steps):
        if not active:
            break
        results = vec.step(active, _actions(len(active)))
        for i, (_, te, tr, o, _) in zip(list(active), results):
            obs[i].append(o)
            if te or tr:
                active.remove(i)
    return obs


def _rng_round_trip(vec, n: int) -> None:
    vec.reset(list(range(n)), [11 + i for i in range(n)])
    saved = vec.rng_states()
    assert len(saved) == n
    if saved[0] is None:
        pytest.skip("PistonballEnv.rng_state() returns None: the env cannot save its generator yet")
    after_save = _episode_obs(vec, n)
    for _ in range(3):
        _episode_obs(vec, n)
    assert vec.rng_states() != saved, "the episodes did not advance the generators: the test proves nothing"
    vec.set_rng_states(saved)
    assert vec.rng_states() == saved
    restored = _episode_obs(vec, n)
    assert [len(o) for o in restored] == [len(o) for o in after_save]
    for a, b in zip(after_save, restored):
        np.testing.assert_array_equal(np.stack(a), np.stack(b))
    with pytest.raises(ValueError, match="states for"):
        vec.set_rng_states(saved[:-1])


def test_rng_states_round_trip_in_process(cfg):
    from decomarl.runners.make_env import make_env
    from decomarl.runners.vec_env import InProcessVecEnv
    vec = InProcessVecEnv([make_env(cfg) for _ in range(2)])
    try:
        _rng_round_trip(vec, 2)
    finally:
        vec.close()


def test_rng_states_round_trip_in_workers(cfg):
    from decomarl.runners.make_env import make_env
    if make_env(cfg).rng_state() is None:  # checked here too: no workers built just to skip
        pytest.skip("PistonballEnv.rng_state() returns None: the env cannot save its generator yet")
    vec = _vec(cfg, 2)
    try:
        _rng_round_trip(vec, 2)
        t0 = time.monotonic()  # healthy workers: closed cleanly, without waiting out the kill grace
        vec.close()
        assert time.monotonic() - t0 < 0.8
        assert [p.exitcode for p in vec.procs] == [0, 0]
    finally:
        _cleanup(vec)


_EXIT_WITHOUT_CLOSE = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from conftest import make_cfg
    from decomarl.runners.vec_env import SubprocVecEnv

    if __name__ == "__main__":
        cfg = make_cfg("jad3", "pistonball_continuous", {{"env_args.n_pistons": 3}})
        vec = SubprocVecEnv(cfg.to_dict(), 1, cfg.plugins, step_timeout=120)
        vec.info()
        print(vec.procs[0].pid, flush=True)
        # leaves without close(): multiprocessing's own exit handler would SIGTERM the worker (which
        # ignores it) and then wait for it forever, unless the vec env closes its workers first
""")


def test_exit_without_close_does_not_hang():
    script = _EXIT_WITHOUT_CLOSE.format(tests=os.path.join(ROOT, "tests"))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    worker = None
    try:
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err[-2000:]
        worker = int(out.split()[0])
        assert _gone(worker), "the worker outlived its parent's exit"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=5)
        if worker is not None and not _gone(worker):
            _signal(worker, signal.SIGKILL)
