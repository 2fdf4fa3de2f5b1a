"""Several envs stepped together: in this process, or each in its own worker process.

A worker that raises sends its traceback back; a worker that dies is noticed within half a
second. Either way the run ends with ``EnvWorkerError`` naming the worker, never a hang.
"""
from __future__ import annotations

import multiprocessing as mp
import traceback
from typing import Any, Sequence

import numpy as np

from ..envs.base import EnvInfo, MultiAgentEnv

StepResult = tuple[float, bool, bool, np.ndarray, np.ndarray]


class EnvWorkerError(RuntimeError):
    """An env worker process raised or died."""


class InProcessVecEnv:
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

    def close(self) -> None:
        for e in self.envs:
            e.close()


def _worker(remote: Any, cfg: dict, plugins: list[str]) -> None:
    """Body of one env process: build the env, then answer reset/step/info/close."""
    try:
        from ..config_view import FrozenConfig
        from ..registry import load_components
        from .make_env import make_env
        load_components(plugins)
        env = make_env(FrozenConfig(cfg))
    except Exception:  # noqa: BLE001 - sent to the parent as text
        remote.send(("error", traceback.format_exc()))
        return
    while True:
        cmd, data = remote.recv()
        try:
            if cmd == "reset":
                remote.send(("ok", env.reset(seed=data)))
            elif cmd == "step":
                r, te, tr, _ = env.step(data)
                remote.send(("ok", (r, te, tr, env.get_obs(), env.get_state())))
            elif cmd == "info":
                remote.send(("ok", env.get_env_info()))
            elif cmd == "close":
                env.close()
                remote.send(("ok", None))
                return
        except Exception:  # noqa: BLE001
            remote.send(("error", traceback.format_exc()))


class SubprocVecEnv:
    """``n`` envs, each in a spawned worker process."""

    def __init__(self, cfg: dict, n: int, plugins: Sequence[str] = ()) -> None:
        ctx = mp.get_context("spawn")
        self.remotes, self.procs = [], []
        for _ in range(n):
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, cfg, list(plugins)), daemon=True)
            p.start()
            child.close()
            self.remotes.append(parent)
            self.procs.append(p)

    def _recv(self, i: int) -> Any:
        remote, proc = self.remotes[i], self.procs[i]
        while not remote.poll(0.5):
            if not proc.is_alive():
                raise EnvWorkerError(f"env worker {i} died (exit code {proc.exitcode})")
        try:
            status, data = remote.recv()
        except EOFError:
            proc.join(timeout=1)  # reap it, so that the exit code is known
            raise EnvWorkerError(f"env worker {i} died (exit code {proc.exitcode})") from None
        if status == "error":
            last = data.strip().splitlines()[-1]
            raise EnvWorkerError(f"env worker {i} failed: {last}\n{data}")
        return data

    def _call(self, ids: Sequence[int], cmd: str, args: Sequence[Any]) -> list[Any]:
        for i, a in zip(ids, args):
            try:
                self.remotes[i].send((cmd, a))
            except (BrokenPipeError, OSError):
                self.procs[i].join(timeout=1)
                raise EnvWorkerError(f"env worker {i} died (exit code {self.procs[i].exitcode})") from None
        return [self._recv(i) for i in ids]

    def info(self) -> EnvInfo:
        return self._call([0], "info", [None])[0]

    def reset(self, ids: Sequence[int], seeds: Sequence[int | None]) -> list[tuple[np.ndarray, np.ndarray]]:
        return self._call(ids, "reset", seeds)

    def step(self, ids: Sequence[int], actions: np.ndarray) -> list[StepResult]:
        return self._call(ids, "step", list(actions))

    def close(self) -> None:
        for i, (remote, proc) in enumerate(zip(self.remotes, self.procs)):
            if proc.is_alive():
                try:
                    remote.send(("close", None))
                    self._recv(i)
                except (EnvWorkerError, BrokenPipeError, OSError):
                    pass
            proc.join(timeout=2)
            if proc.is_alive():
                proc.terminate()
