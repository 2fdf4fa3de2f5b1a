"""Several envs stepped together: in this process, or each in its own worker process.

Worker processes cannot hang a run. Every wait for a worker's answer (reset, step, info,
rng_state, set_rng_state) is bounded by ``step_timeout`` (the config's ``env_step_timeout``);
a worker's start (its process, imports and env build, which it reports once done) has its own,
generous ``start_timeout``; a worker that does not answer in time is reported and all workers are killed. A worker that
raises sends its traceback back; a worker that dies is noticed within half a second. Each
case ends the call with ``EnvWorkerError`` naming the worker and its pid.

Workers ignore SIGINT and SIGTERM: the parent handles them (it saves a checkpoint, then closes
the workers). A worker whose parent died sees end-of-file on its pipe and exits. ``close``
asks each worker to close its env and exit (at once: ``os._exit``), gives them a short grace
(``CLOSE_GRACE``), then kills (SIGKILL) any still there; it never raises or hangs, and runs at
most once (also at interpreter exit or when the vec env is garbage-collected).

Both vec envs save and restore each env's random-generator state (``rng_states`` /
``set_rng_states``) so that a checkpoint can resume the same episodes.
"""
from __future__ import annotations

import atexit
import multiprocessing as mp
import multiprocessing.util  # noqa: F401 - its exit handler is registered before ours (see __init__)
import os
import signal
import sys
import time
import traceback
import weakref
from typing import Any, Sequence

import numpy as np

from ..envs.base import EnvInfo, MultiAgentEnv
from ..errors import RunError

StepResult = tuple[float, bool, bool, np.ndarray, np.ndarray]

#: seconds ``close`` waits for the workers (all together) before it kills them
CLOSE_GRACE = 1.0
START_TIMEOUT = 900.0  # seconds a worker may take to start (a process, torch's import, the env's build)
_POLL = 0.5  # how often a wait checks that its worker is still alive


class EnvWorkerError(RunError):
    """An env worker process raised, died or did not answer in time."""


class InProcessVecEnv:
    """Envs stepped one after the other in this process."""

    def __init__(self, envs: Sequence[MultiAgentEnv]) -> None:
        self.envs = list(envs)

    def info(self) -> EnvInfo:
        return self.envs[0].get_env_info()

    def reset(self, ids: Sequence[int], seeds: Sequence[int | None]) -> list[tuple[np.ndarray, np.ndarray]]:
        return [self.envs[i].reset(seed=s) for i, s in zip(ids, seeds)]

    def step(self, ids: Sequence[int], actions: np.ndarray) -> list[StepResult]:
        out = []
        for i, a in zip(ids, actions):
            env = self.envs[i]
            r, te, tr, _ = env.step(a)
            out.append((r, te, tr, env.get_obs(), env.get_state()))
        return out

    def rng_states(self) -> list[Any]:
        """Each env's random-generator state (``None`` where an env cannot save it), in order."""
        return [e.rng_state() for e in self.envs]

    def set_rng_states(self, states: Sequence[Any]) -> None:
        """Restore what ``rng_states`` returned (one state per env, in order)."""
        _check_count(states, len(self.envs))
        for e, s in zip(self.envs, states):
            e.set_rng_state(s)

    def close(self) -> None:
        for e in self.envs:
            e.close()


def _check_count(states: Sequence[Any], n: int) -> None:
    if len(states) != n:
        raise ValueError(f"set_rng_states: got {len(states)} random-generator states for {n} envs")


def _worker(remote: Any, cfg: dict, plugins: list[str]) -> None:
    """Body of one env process: build the env, then answer commands until 'close' or EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles these, then closes us
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        from ..config.view import FrozenConfig
        from ..registry import load_components
        from .make_env import make_env
        load_components(plugins)
        env = make_env(FrozenConfig(cfg))
    except Exception:  # noqa: BLE001 - sent to the parent as text
        _send_quietly(remote, ("error", traceback.format_exc()))
        return
    if not _send_quietly(remote, ("ok", "ready")):  # started: from here on env_step_timeout applies
        return
    try:
        while True:
            try:
                cmd, data = remote.recv()
            except (EOFError, OSError):
                return  # the parent is gone
            if cmd == "close":
                try:
                    env.close()
                except Exception:  # noqa: BLE001 - closing anyway; shown on the worker's stderr
                    traceback.print_exc()
                _send_quietly(remote, ("ok", None))
                _quick_exit()
            try:
                if cmd == "reset":
                    out: Any = env.reset(seed=data)
                elif cmd == "step":
                    r, te, tr, _ = env.step(data)
                    out = (r, te, tr, env.get_obs(), env.get_state())
                elif cmd == "info":
                    out = env.get_env_info()
                elif cmd == "rng_state":
                    out = env.rng_state()
                elif cmd == "set_rng_state":
                    out = env.set_rng_state(data)
                else:
                    raise ValueError(f"unknown env worker command '{cmd}'")
                reply = ("ok", out)
            except Exception:  # noqa: BLE001
                reply = ("error", traceback.format_exc())
            if not _send_quietly(remote, reply):
                return  # the parent is gone
    finally:  # the parent is gone (or this loop failed): close the env on the way out
        try:
            env.close()
        except Exception:  # noqa: BLE001 - exiting anyway
            pass


def _quick_exit() -> None:
    """End this worker process now: the env is closed, and a normal interpreter shutdown
    (torch and friends loaded) takes longer than ``close`` waits."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001
            pass
    os._exit(0)


def _send_quietly(remote: Any, msg: Any) -> bool:
    """Send ``msg`` (an answer that cannot be pickled is sent as an error); False when the parent is gone."""
    try:
        remote.send(msg)
        return True
    except OSError:
        return False
    except Exception:  # noqa: BLE001 - pickling failed before anything was written
        return _send_quietly(remote, ("error", traceback.format_exc()))


def _shutdown(procs: list[Any], remotes: list[Any], grace: float) -> None:
    """Ask every worker to close, wait up to ``grace`` seconds in all, kill (SIGKILL) the rest.
    Never raises."""
    deadline = time.monotonic() + grace
    waiting = []
    for remote, proc in zip(remotes, procs):
        try:
            if proc.is_alive():
                remote.send(("close", None))
                waiting.append(remote)
        except Exception:  # noqa: BLE001 - dead or stopped: killed below
            pass
    for remote in waiting:  # drain until the close reply (a pending answer may come first)
        try:
            while remote.poll(max(0.0, deadline - time.monotonic())):
                status, data = remote.recv()
                if status == "ok" and data is None:
                    break
        except Exception:  # noqa: BLE001
            pass
    for proc in procs:
        try:
            proc.join(max(0.0, deadline - time.monotonic()))
        except Exception:  # noqa: BLE001
            pass
    _kill(procs)
    for remote in remotes:
        try:
            remote.close()
        except Exception:  # noqa: BLE001
            pass


def _kill(procs: list[Any]) -> None:
    """SIGKILL (which also ends a SIGSTOPped process) every live worker and reap it. Never raises."""
    for proc in procs:
        try:
            if proc.is_alive():
                proc.kill()
        except Exception:  # noqa: BLE001
            pass
    for proc in procs:
        try:
            proc.join(1.0)
        except Exception:  # noqa: BLE001
            pass


class SubprocVecEnv:
    """``n`` envs, each in a spawned worker process.

    ``step_timeout``: the longest any call waits for a worker's answer, in seconds, once the
    worker has started; starting (the process, its imports, building the env) has its own
    ``start_timeout``. It may be changed between calls.
    """

    def __init__(self, cfg: dict, n: int, plugins: Sequence[str] = (), step_timeout: float = 600.0,
                 start_timeout: float = START_TIMEOUT) -> None:
        self.step_timeout, self.start_timeout = float(step_timeout), float(start_timeout)
        self.started: list[bool] = []
        ctx = mp.get_context("spawn")
        self.remotes: list[Any] = []
        self.procs: list[Any] = []
        # closes the workers once: on close(), at interpreter exit (before multiprocessing's own
        # exit handler, which would wait forever on workers that ignore its SIGTERM) or when collected
        self._finalizer = weakref.finalize(self, _shutdown, self.procs, self.remotes, CLOSE_GRACE)
        atexit.register(self._finalizer)  # runs before multiprocessing's handler (atexit is LIFO)
        try:
            for _ in range(n):
                parent, child = ctx.Pipe()
                p = ctx.Process(target=_worker, args=(child, cfg, list(plugins)), daemon=True)
                try:
                    p.start()
                except BaseException:
                    parent.close()
                    raise
                finally:
                    child.close()
                self.remotes.append(parent)
                self.procs.append(p)
                self.started.append(False)
        except BaseException:
            self.close()
            raise

    def _died(self, i: int) -> EnvWorkerError:
        proc = self.procs[i]
        proc.join(timeout=1)  # reap it, so that the exit code is known
        return EnvWorkerError(f"env worker {i} (pid {proc.pid}) died (exit code {proc.exitcode})")

    def _timed_out(self, i: int, cmd: str) -> EnvWorkerError:
        pid = self.procs[i].pid
        _kill(self.procs)
        self.close()
        if cmd == "start":
            return EnvWorkerError(f"env worker {i} (pid {pid}) did not start within {self.start_timeout:g} s "
                                  f"(building its env); stopped")
        return EnvWorkerError(f"env worker {i} (pid {pid}) did not answer '{cmd}' within "
                              f"{self.step_timeout:g} s (env_step_timeout); stopped")

    def _await_start(self, ids: Sequence[int]) -> None:
        """Wait (``start_timeout``) for the workers of ``ids`` that have not said they started."""
        deadline = time.monotonic() + self.start_timeout
        for i in ids:
            if not self.started[i]:
                self._recv(i, "start", deadline)
                self.started[i] = True

    def _recv(self, i: int, cmd: str, deadline: float) -> Any:
        remote, proc = self.remotes[i], self.procs[i]
        try:
            while not remote.poll(min(_POLL, max(0.0, deadline - time.monotonic()))):
                if not proc.is_alive():
                    raise self._died(i)
                if time.monotonic() >= deadline:
                    raise self._timed_out(i, cmd)
            status, data = remote.recv()
        except (EOFError, OSError):
            raise self._died(i) from None
        if status == "error":
            last = data.strip().splitlines()[-1]
            raise EnvWorkerError(f"env worker {i} failed: {last}\n{data}")
        return data

    def _call(self, ids: Sequence[int], cmd: str, args: Sequence[Any]) -> list[Any]:
        if not self._finalizer.alive:
            raise EnvWorkerError(f"env workers are closed; cannot '{cmd}'")
        ids = [int(i) for i in ids]
        self._await_start(ids)
        for i, a in zip(ids, args):
            try:
                self.remotes[i].send((cmd, a))
            except (EOFError, OSError):
                raise self._died(i) from None
        deadline = time.monotonic() + self.step_timeout
        return [self._recv(i, cmd, deadline) for i in ids]

    def info(self) -> EnvInfo:
        return self._call([0], "info", [None])[0]

    def reset(self, ids: Sequence[int], seeds: Sequence[int | None]) -> list[tuple[np.ndarray, np.ndarray]]:
        return self._call(ids, "reset", seeds)

    def step(self, ids: Sequence[int], actions: np.ndarray) -> list[StepResult]:
        return self._call(ids, "step", list(actions))

    def rng_states(self) -> list[Any]:
        """Each env's random-generator state (``None`` where an env cannot save it), in order."""
        n = len(self.procs)
        return self._call(range(n), "rng_state", [None] * n)

    def set_rng_states(self, states: Sequence[Any]) -> None:
        """Restore what ``rng_states`` returned (one state per env, in order)."""
        _check_count(states, len(self.procs))
        self._call(range(len(self.procs)), "set_rng_state", list(states))

    def close(self) -> None:
        """Close the workers: a short grace, then SIGKILL. Never raises; a second call does nothing."""
        try:
            self._finalizer()
            atexit.unregister(self._finalizer)
        except Exception:  # noqa: BLE001
            pass
