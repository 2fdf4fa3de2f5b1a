"""Any PettingZoo ParallelEnv, by module path and kwargs, as a shared-reward adapter (SPEC §2.4).

env_args:

* ``env``: the module, e.g. ``pettingzoo.sisl.multiwalker_v10``; its ``parallel_env(**kwargs)``
  builds the env (any importable module with such a function works, a user's own included).
* ``kwargs``: a mapping passed to ``parallel_env``.
* ``reward``: ``sum`` or ``mean`` of the per-agent rewards of a step, the shared reward. ``mean``
  averages over the agents that got a reward that step (the live ones), not over all agents.
* ``episode_limit``: 0 = read it: ``kwargs['max_cycles']``, else a ``max_cycles`` attribute of the
  env, its ``unwrapped`` or ``unwrapped.env`` (multiwalker keeps it there); N >= 1 sets it (the
  runner then ends an episode after N steps, truncated, whatever the env does).
* ``render_mode``: '' = none (``render()`` then raises); else passed to ``parallel_env``.

Agents are ``possible_agents``, in order. Actions: every agent's space is a Box (all the same
size) or a Discrete (all the same n); anything else is a one-line ``env_args.env`` error. Box
actions pass through (reshaped to the agent's shape) when all agents have the same finite bounds,
which the EnvInfo then gives per dimension; when the agents' bounds differ, every agent acts in
[-1, 1], mapped linearly to its own bounds. Discrete choice ``i`` is the space's ``start + i``;
``get_avail_actions`` uses an ``action_mask`` in the agent's info when the env gives one.

Observations are flattened (``gymnasium.spaces.flatten``) and zero-padded to the largest agent's
size. The state is the env's ``state()`` (flattened) when it has a ``state_space``, else the
agents' padded observations one after the other. Where ``state()`` raises (multiwalker's does once
a fallen walker has been removed, ``remove_on_fall``), the last state it gave stands in, with a
warning, counted in ``get_stats()['state_fallbacks']``.

Agents that leave early (terminated or truncated while others go on) are masked, not crashed on:
their observation is zeros from the step after their last one (the step they leave on still shows
the observation the env returned), their actions are not sent to the env (:attr:`alive` says who
is still in). The episode ends when no agent is left (or all remaining are done); it is
``terminated`` when every agent that acted in the last step terminated, else ``truncated`` (a
time-limit cut, e.g. ``max_cycles``).

Random state (``rng_state``): every numpy ``Generator`` reachable through the attributes of the
env's own objects (the env's package, PettingZoo and Gymnasium objects, and lists/dicts of them;
not Box2D/pymunk/pygame internals), found breadth first and named by its attribute path.
The integer seeds kept beside them (attributes named ``*seed*``) are saved too: multiwalker
re-creates its walkers on every reset, seeded from its ``seed_val``. State held anywhere else
(Python's ``random``, a C library's own generator) is not saved.
"""
from __future__ import annotations

import importlib
import pkgutil
import re
import warnings
from collections import deque
from typing import Any, Mapping, Sequence

import gymnasium
import numpy as np

from ..registry import envs
from .base import EnvInfo, MultiAgentEnv, check_env_args, generator_state, set_generator_state
from .headless import pygame_frame

REWARDS = ("sum", "mean")
DEFAULT_ENV = "pettingzoo.sisl.multiwalker_v10"


def _line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def plain(v: Any) -> Any:
    """Config values as YAML gives them: mappings -> dicts, tuples -> lists (the run's config is frozen)."""
    if isinstance(v, Mapping):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    return v


def _siblings(env: str) -> str:
    """`` (available in pettingzoo.sisl: multiwalker_v10, pursuit_v6)`` when ``env``'s package imports."""
    package = env.rpartition(".")[0]
    if not package:
        return ""
    try:
        path = importlib.import_module(package).__path__
    except (ImportError, AttributeError):
        return ""
    names = sorted(m.name for m in pkgutil.iter_modules(path) if re.search(r"_v\d+$", m.name))
    return f" (available in {package}: {', '.join(names)})" if names else ""


def make_parallel_env(env: Any, kwargs: Mapping[str, Any] | None, render_mode: str | None) -> Any:
    """``import env; env.parallel_env(**kwargs)`` with one-line errors naming the env_args key."""
    if not isinstance(env, str) or not env:
        raise ValueError(f"env_args.env: expected a module path such as 'pettingzoo.sisl.multiwalker_v10', got {env!r}")
    if kwargs is not None and not isinstance(kwargs, Mapping):
        raise ValueError(f"env_args.kwargs: expected a mapping (or null), got {type(kwargs).__name__} {kwargs!r}")
    try:
        module = importlib.import_module(env)
    except ImportError as e:
        raise ValueError(f"env_args.env: cannot import {env!r}: {_line(e)}{_siblings(env)}") from None
    factory = getattr(module, "parallel_env", None)
    if not callable(factory):
        raise ValueError(f"env_args.env: module {env!r} has no parallel_env() (AEC-only envs do not fit)")
    kw = plain(kwargs or {})
    if render_mode:
        kw["render_mode"] = render_mode
    try:
        return factory(**kw)
    except TypeError as e:
        raise ValueError(f"env_args.kwargs: {env}.parallel_env rejects them: {_line(e)}") from None


def action_spec(par: Any, name: str) -> dict[str, Any]:
    """How the agents' action spaces map to EnvInfo; a one-line error for unsupported spaces."""
    spaces = gymnasium.spaces
    agents = list(par.possible_agents)
    sp = [par.action_space(a) for a in agents]
    kinds = {type(s).__name__ for s in sp}
    if all(isinstance(s, spaces.Discrete) for s in sp):
        ns = {int(s.n) for s in sp}
        if len(ns) > 1:
            raise ValueError(f"env_args.env: {name}'s agents have Discrete action spaces of different sizes "
                             f"{sorted(ns)}; all must be the same")
        return {"type": "discrete", "n": ns.pop(), "start": [int(s.start) for s in sp]}
    if all(isinstance(s, spaces.Box) for s in sp):
        sizes = {int(np.prod(s.shape)) for s in sp}
        if len(sizes) > 1:
            raise ValueError(f"env_args.env: {name}'s agents have Box action spaces of different sizes "
                             f"{sorted(sizes)}; all must be the same")
        low = np.stack([np.asarray(s.low, np.float64).ravel() for s in sp])
        high = np.stack([np.asarray(s.high, np.float64).ravel() for s in sp])
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise ValueError(f"env_args.env: {name}'s action bounds are not all finite; continuous actions need bounds")
        same = bool((low == low[0]).all() and (high == high[0]).all())
        return {"type": "continuous", "n": sizes.pop(), "rescale": not same, "low": low, "high": high,
                "shapes": [s.shape for s in sp], "dtypes": [s.dtype for s in sp]}
    raise ValueError(f"env_args.env: {name}'s action spaces are {', '.join(sorted(kinds))}; the pettingzoo adapter "
                     f"needs every agent's to be a Box or every agent's a Discrete")


# ------------------------------------------------------------------ random generators
def _allowed(obj: Any, packages: set[str]) -> bool:
    mod = getattr(type(obj), "__module__", "") or ""
    return mod.split(".")[0] in packages


def find_generators(root: Any, packages: set[str], max_depth: int = 10,
                    max_nodes: int = 20000) -> tuple[list[tuple[list, np.random.Generator]], list[tuple[list, Any]]]:
    """Every distinct numpy Generator reachable from ``root`` through the attributes of objects
    whose class comes from ``packages``, and lists/tuples/dicts (breadth first, so each is named by
    its shortest path), and the integer seeds kept beside them (attributes named ``*seed*`` holding
    an int or None, e.g. multiwalker's ``seed_val``, which re-seeds its walkers on every reset).
    Returns ``(generators, seeds)`` as lists of ``(path, value)``."""
    gens: list[tuple[list, np.random.Generator]] = []
    seeds: list[tuple[list, Any]] = []
    seen: set[int] = {id(root)}
    queue: deque = deque([(root, [], 0)])
    nodes = 0
    while queue and nodes < max_nodes:
        obj, path, depth = queue.popleft()
        nodes += 1
        if isinstance(obj, np.random.Generator):
            gens.append((path, obj))
            continue
        if depth >= max_depth:
            continue
        if isinstance(obj, dict):
            children = [(["k", k], v) for k, v in obj.items() if isinstance(k, (str, int))]
        elif isinstance(obj, (list, tuple)):
            children = [(["i", i], v) for i, v in enumerate(obj)]
        elif _allowed(obj, packages) and hasattr(obj, "__dict__"):
            children = [(["a", k], v) for k, v in vars(obj).items()]
            seeds += [(path + [step], None if v is None else int(v)) for step, v in children
                      if "seed" in step[1] and (v is None or (isinstance(v, (int, np.integer))
                                                              and not isinstance(v, bool)))]
        else:
            continue
        for step, child in children:
            if id(child) in seen or isinstance(child, (str, bytes, int, float, bool, np.ndarray, type(None))):
                continue
            if not (isinstance(child, (np.random.Generator, dict, list, tuple)) or _allowed(child, packages)):
                continue
            seen.add(id(child))
            queue.append((child, path + [step], depth + 1))
    return gens, seeds


def resolve_path(root: Any, path: Sequence[Sequence[Any]]) -> Any:
    """The object at ``path`` (as ``find_generators`` names it) below ``root``; None if absent."""
    obj = root
    for kind, key in path:
        try:
            obj = getattr(obj, key) if kind == "a" else obj[key]
        except (AttributeError, KeyError, IndexError, TypeError):
            return None
    return obj


@envs.register("pettingzoo")
class PettingZooEnv(MultiAgentEnv):
    """A PettingZoo ParallelEnv with a shared reward (see the module doc)."""

    action_types = ("discrete", "continuous")
    ARGS = ("env", "kwargs", "reward", "episode_limit", "render_mode")

    @classmethod
    def action_type_for(cls, env_args: Mapping[str, Any]) -> str:
        """Builds the env to read its action spaces (an unknown env or bad kwargs fail here)."""
        par = make_parallel_env(env_args.get("env", DEFAULT_ENV), env_args.get("kwargs"), None)
        try:
            return action_spec(par, str(env_args.get("env", DEFAULT_ENV)))["type"]
        finally:
            par.close()

    def __init__(self, env: str = DEFAULT_ENV, kwargs: Mapping[str, Any] | None = None,
                 reward: str = "sum", episode_limit: int = 0, render_mode: str | None = "",
                 **unknown: Any) -> None:
        check_env_args("pettingzoo", unknown, self.ARGS)
        if reward not in REWARDS:
            raise ValueError(f"env_args.reward: must be one of {', '.join(REWARDS)}, got {reward!r}")
        if isinstance(episode_limit, bool) or not isinstance(episode_limit, int) or episode_limit < 0:
            raise ValueError(f"env_args.episode_limit: must be 0 (read max_cycles) or >= 1, got {episode_limit!r}")
        if render_mode is not None and not isinstance(render_mode, str):
            raise ValueError(f"env_args.render_mode: expected a string ('' or e.g. 'rgb_array'), got {render_mode!r}")
        self.name = env
        self.reward_mode = reward
        self.render_mode = render_mode or None
        self._par = make_parallel_env(env, kwargs, self.render_mode)
        try:
            self._setup(plain(kwargs or {}), int(episode_limit))
        except Exception:
            self._par.close()
            raise

    def _setup(self, kwargs: Mapping[str, Any], episode_limit: int) -> None:
        par, spaces = self._par, gymnasium.spaces
        self.agents = list(par.possible_agents)
        self.n_agents = len(self.agents)
        if self.n_agents == 0:
            raise ValueError(f"env_args.env: {self.name} has no possible_agents")
        self._spec = spec = action_spec(par, self.name)
        self.n_actions = int(spec["n"])
        if spec["type"] == "continuous":
            low, high = spec["low"], spec["high"]
            if spec["rescale"]:
                self._low, self._half = low, (high - low) / 2.0
                bounds = ((-1.0,) * self.n_actions, (1.0,) * self.n_actions)
            else:
                bounds = (tuple(float(x) for x in low[0]), tuple(float(x) for x in high[0]))
        else:
            bounds = ((), ())

        self._obs_spaces = [par.observation_space(a) for a in self.agents]
        self._obs_dims = [int(spaces.flatdim(s)) for s in self._obs_spaces]
        self.obs_shape = max(self._obs_dims)
        self._state_space = getattr(par, "state_space", None)
        self.has_state = self._state_space is not None
        self.state_shape = (int(spaces.flatdim(self._state_space)) if self.has_state
                            else self.n_agents * self.obs_shape)

        limit = episode_limit or kwargs.get("max_cycles")
        if not limit:
            for holder in (par, getattr(par, "unwrapped", None), getattr(getattr(par, "unwrapped", None), "env", None)):
                limit = getattr(holder, "max_cycles", None) if holder is not None else None
                if isinstance(limit, int) and not isinstance(limit, bool) and limit > 0:
                    break
                limit = None
        if not limit:
            raise ValueError(f"env_args.episode_limit: cannot read max_cycles from {self.name}; set episode_limit >= 1")
        self.episode_limit = int(limit)
        self._info = EnvInfo(self.n_agents, self.obs_shape, self.state_shape, self.episode_limit, spec["type"],
                             self.n_actions, *bounds)
        top = self.name.split(".")[0]
        self._rng_packages = {top, "pettingzoo", "gymnasium"}
        self._obs = np.zeros((self.n_agents, self.obs_shape), dtype=np.float32)
        self._state: np.ndarray | None = None
        self._alive = np.zeros(self.n_agents, dtype=bool)
        self._masks: dict[int, np.ndarray] = {}
        self._done = True
        self._last_state = np.zeros(self.state_shape, dtype=np.float32)
        self._state_failures = 0

    @classmethod
    def from_args(cls, env_args: Mapping[str, Any]) -> "PettingZooEnv":
        check_env_args("pettingzoo", env_args, cls.ARGS)
        return cls(**env_args)

    # ---------------------------------------------------------------- episode
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        obs, infos = self._par.reset(seed=seed)
        live = set(self._par.agents)
        self._alive = np.array([a in live for a in self.agents], dtype=bool)
        self._set_obs(obs, infos)
        self._done = False
        return self.get_obs(), self.get_state()

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]:
        if self._done:
            raise RuntimeError("pettingzoo: step() after the episode ended; call reset()")
        acting = list(self._par.agents)
        act = self.env_actions(actions, acting)
        obs, rewards, terms, truncs, infos = self._par.step(act)
        values = [float(r) for r in rewards.values()]
        reward = (sum(values) if self.reward_mode == "sum" else (sum(values) / len(values) if values else 0.0))
        live = set(self._par.agents)
        self._alive = np.array([a in live for a in self.agents], dtype=bool)
        self._set_obs(obs, infos)
        done = not live or all(terms.get(a, False) or truncs.get(a, False) for a in live)
        truncated = done and any(truncs.get(a, False) and not terms.get(a, False) for a in acting)
        terminated = done and not truncated
        self._done = done
        return reward, terminated, truncated, {"alive": self._alive.copy()}

    def env_actions(self, actions: Sequence | np.ndarray, acting: Sequence[str] | None = None) -> dict[str, Any]:
        """The env's action dict for per-agent ``actions``, for the ``acting`` agents only (default:
        those still in); a departed agent's entry is ignored."""
        acting = list(self._par.agents) if acting is None else list(acting)
        spec, idx = self._spec, {a: i for i, a in enumerate(self.agents)}
        a = np.asarray(actions)
        out: dict[str, Any] = {}
        if spec["type"] == "discrete":
            a = a.reshape(self.n_agents, -1)[:, 0]
            for name in acting:
                i = idx[name]
                out[name] = int(a[i]) + spec["start"][i]
            return out
        a = a.astype(np.float64).reshape(self.n_agents, self.n_actions)
        for name in acting:
            i = idx[name]
            ai = a[i]
            if spec["rescale"]:
                ai = self._low[i] + (ai + 1.0) * self._half[i]
            out[name] = ai.astype(spec["dtypes"][i], copy=False).reshape(spec["shapes"][i])
        return out

    def _set_obs(self, obs: Mapping[str, Any], infos: Mapping[str, Any]) -> None:
        self._obs = np.zeros((self.n_agents, self.obs_shape), dtype=np.float32)
        self._masks = {}
        for i, name in enumerate(self.agents):
            if name in obs:
                o = gymnasium.spaces.flatten(self._obs_spaces[i], obs[name])
                self._obs[i, :self._obs_dims[i]] = o
            mask = (infos.get(name) or {}).get("action_mask") if isinstance(infos, Mapping) else None
            if mask is not None and self._spec["type"] == "discrete":
                self._masks[i] = np.asarray(mask, dtype=np.float32).reshape(self.n_actions)
        self._state = None

    def get_obs(self) -> np.ndarray:
        return self._obs.copy()

    def get_state(self) -> np.ndarray:
        if self._state is None:
            if self.has_state:
                try:
                    s = gymnasium.spaces.flatten(self._state_space, self._par.state())
                    self._state = np.asarray(s, dtype=np.float32)
                    self._last_state = self._state
                except Exception as e:  # noqa: BLE001 - e.g. multiwalker's state() after a walker was removed
                    self._state_failures += 1
                    if self._state_failures == 1:
                        warnings.warn(f"pettingzoo: {self.name}.state() raised {type(e).__name__}: {_line(e)}; "
                                      f"using the last state it gave (counted in get_stats()['state_fallbacks'])")
                    self._state = self._last_state
            else:
                self._state = self._obs.reshape(-1).copy()
        return self._state.copy()

    def get_avail_actions(self) -> np.ndarray:
        avail = np.ones((self.n_agents, self.n_actions), dtype=np.float32)
        for i, m in self._masks.items():
            if self._alive[i] and m.any():
                avail[i] = m
        return avail

    def get_env_info(self) -> EnvInfo:
        return self._info

    def get_stats(self) -> dict[str, float]:
        return {"state_fallbacks": float(self._state_failures)} if self._state_failures else {}

    @property
    def alive(self) -> np.ndarray:
        """(n_agents,) bool: the agents still in the episode."""
        return self._alive.copy()

    @property
    def par_env(self) -> Any:
        """The wrapped PettingZoo ParallelEnv."""
        return self._par

    # ------------------------------------------------------------------ misc
    def render(self) -> np.ndarray:
        """The env's ``render()`` as an RGB frame (needs ``render_mode='rgb_array'``), pygame drawing
        with ``SDL_VIDEODRIVER=dummy``."""
        if self.render_mode is None:
            raise RuntimeError("pettingzoo: built without a render mode; set env_args.render_mode=rgb_array")
        return pygame_frame(self._par.render, f"pettingzoo {self.name}")

    def rng_state(self) -> dict:
        gens, seeds = find_generators(self._par, self._rng_packages)
        return {"generators": [[path, generator_state(g)] for path, g in gens],
                "seeds": [[path, v] for path, v in seeds]}

    def set_rng_state(self, state: Mapping[str, Any]) -> None:
        """Restore what ``rng_state`` gave; paths this env does not have (objects an env builds
        during an episode) are skipped."""
        for path, value in state.get("seeds", []):
            owner = resolve_path(self._par, path[:-1])
            if owner is not None and hasattr(owner, path[-1][1]):
                setattr(owner, path[-1][1], value)
        for path, gstate in state["generators"]:
            g = resolve_path(self._par, path)
            if isinstance(g, np.random.Generator):
                set_generator_state(g, gstate)
            elif g is not None:
                raise ValueError(f"pettingzoo: rng_state holds a generator at {path!r}; this env has a "
                                 f"{type(g).__name__} there")

    def close(self) -> None:
        if self._par is not None:
            self._par.close()
            self._par = None
