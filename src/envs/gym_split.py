"""Any Gymnasium env with a Box action, its action dimensions split among agents (SPEC §2.4).

env_args:

* ``id``: a Gymnasium env id (``HalfCheetah-v5``, ``Swimmer-v5``, ``Pendulum-v1``, ...), made with
  ``gymnasium.make(id, **kwargs)``.
* ``partition``: ``per_dim`` (or null) = one action dimension per agent, in the env's order;
  ``auto`` (MuJoCo envs) = one agent per limb of the robot's kinematic tree, the root body's own
  actuators an agent of their own (``body_partition`` says how; docs/partitions.md lists what it
  gives per robot); an int ``k`` = k agents of contiguous dims, as equal as possible (the first
  ``n % k`` one dim larger); else a list of non-empty lists of action indices (into the flattened
  action vector), every index exactly once. Agent ``i`` controls the dims ``partition[i]``, in the
  order listed.
* ``obs_slices``: null = every agent observes the full (flattened) observation; ``auto`` (the
  Gymnasium MuJoCo robots whose observation layout ``body_partition.OBS_LAYOUTS`` knows) = each
  agent its own joints' positions and velocities, then the root body's; else one list of
  observation indices per agent. Agents with fewer indices get zeros after theirs (``obs_shape``
  is the longest list).
* ``kwargs``: a mapping passed to ``gymnasium.make`` (e.g. ``ctrl_cost_weight``, ``xml_file``).
* ``max_episode_steps``: 0 = the env's own TimeLimit (its registered ``max_episode_steps``; an env
  registered without one needs a value here); N >= 1 replaces it. A time-limit end is
  ``truncated``, a true terminal state (e.g. Hopper falling) ``terminated``, as the env says.
* ``render_mode``: '' = none (``render()`` then raises); e.g. ``rgb_array`` to render frames.

Shared reward = the env's reward. The state is the full flattened observation (Dict/Tuple
observation spaces are flattened with ``gymnasium.spaces.flatten``).

Actions, the choices made here:

* ``n_actions`` is the size of the largest group; an agent with fewer dims ignores its trailing
  (padded) entries. ``step`` takes one (n_agents, n_actions) array (or a list of per-agent
  vectors) and writes ``global[partition[i][k]] = actions[i, k]``; :meth:`GymSplitEnv.global_action`
  and :meth:`GymSplitEnv.agent_actions` convert between the two forms.
* Bounds: when every action dim of the env has the same finite bounds [l, h], the EnvInfo says
  [l, h] for every agent's dims (padded ones included) and actions pass through unchanged, as the
  env gets them (no clipping: the env clips, or not, as it always does). When the bounds differ
  between dims, every agent acts in [-1, 1] (so EnvInfo says [-1, 1]) and dim ``j`` gets
  ``low[j] + (a + 1) / 2 * (high[j] - low[j])`` (linear, unclipped). Non-finite bounds are an
  error (the actors scale their tanh output to the bounds).
* The single-agent view (``single_agent_view: true``) reshapes the joint action agent by agent,
  ``(n_agents, n_actions)``. With the default partition and equal bounds that is exactly the
  original env's action vector, so the view steps as the original env does for the same action.
  With another partition the joint action is the agents' pieces one after the other (padded
  entries included), e.g. partition [[2, 0], [1]] -> joint [a2, a0, a1, pad].
"""
from __future__ import annotations

import sys
from typing import Any, Mapping, Sequence

import gymnasium
import numpy as np

from ..registry import envs
from . import body_partition
from .base import EnvInfo, MultiAgentEnv, check_env_args, generator_state, set_generator_state
from .headless import pygame_frame, rgb_frame, use_offscreen_gl


def _line(e: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(e).split()) or type(e).__name__


def make_gym_env(env_id: Any, kwargs: Mapping[str, Any] | None, max_episode_steps: int,
                 render_mode: str | None) -> gymnasium.Env:
    """``gymnasium.make`` with one-line errors naming the env_args key at fault."""
    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"env_args.id: expected a Gymnasium env id such as 'HalfCheetah-v5', got {env_id!r}")
    if kwargs is not None and not isinstance(kwargs, Mapping):
        raise ValueError(f"env_args.kwargs: expected a mapping (or null), got {type(kwargs).__name__} {kwargs!r}")
    kw = dict(kwargs or {})
    if max_episode_steps > 0:
        kw["max_episode_steps"] = int(max_episode_steps)
    if render_mode:
        kw["render_mode"] = render_mode
    err = gymnasium.error
    try:
        return gymnasium.make(env_id, **kw)
    except (err.NameNotFound, err.NamespaceNotFound, err.VersionNotFound, err.UnregisteredEnv) as e:
        raise ValueError(f"env_args.id: unknown Gymnasium env {env_id!r} ({_line(e)})") from None
    except TypeError as e:
        raise ValueError(f"env_args.kwargs: gymnasium.make({env_id!r}) rejects them: {_line(e)}") from None
    except (err.Error, ImportError, ModuleNotFoundError) as e:
        raise ValueError(f"env_args.id: cannot make {env_id!r}: {_line(e)}") from None


def contiguous_partition(k: int, n_dims: int) -> list[list[int]]:
    """``k`` agents of contiguous action dims, as equal as possible (the first ``n_dims % k`` one larger)."""
    if not 1 <= k <= n_dims:
        raise ValueError(f"env_args.partition: {k} agents for {n_dims} action dims; expected 1..{n_dims}")
    return [a.tolist() for a in np.array_split(np.arange(n_dims), k)]


def resolve_partition(partition: Any, n_dims: int, env: gymnasium.Env, env_id: str) -> list[list[int]]:
    """``partition`` as lists of action indices: a name (``per_dim``, ``auto``), an int k or lists."""
    key = "env_args.partition"
    if partition is None or partition == "per_dim":
        return [[j] for j in range(n_dims)]
    if partition == "auto":
        model = body_partition.mujoco_model(env)
        if model is None:
            raise ValueError(f"{key}: auto needs a MuJoCo env and {env_id} is not one; "
                             f"use per_dim, a number of agents or lists of action indices")
        return body_partition.limb_partition(model)[0]
    if isinstance(partition, str) and partition.strip().isdigit():
        partition = int(partition)
    if isinstance(partition, (int, np.integer)) and not isinstance(partition, bool):
        return contiguous_partition(int(partition), n_dims)
    if isinstance(partition, str):
        raise ValueError(f"{key}: unknown name {partition!r}; expected auto, per_dim, a number of agents "
                         f"or lists of action indices")
    return check_partition(partition, n_dims)


def check_partition(partition: Any, n_dims: int) -> list[list[int]]:
    """The partition as lists of ints; a one-line ``env_args.partition`` error unless it covers
    each of the ``n_dims`` action indices exactly once."""
    key = "env_args.partition"
    if partition is None:
        return [[j] for j in range(n_dims)]
    if not isinstance(partition, (list, tuple)) or not partition:
        raise ValueError(f"{key}: expected a non-empty list of lists of action indices, got {partition!r}")
    seen: dict[int, int] = {}
    groups: list[list[int]] = []
    for i, group in enumerate(partition):
        if not isinstance(group, (list, tuple)) or not group:
            raise ValueError(f"{key}: group {i} must be a non-empty list of action indices, got {group!r}")
        out = []
        for j in group:
            if isinstance(j, bool) or not isinstance(j, (int, np.integer)):
                raise ValueError(f"{key}: group {i} holds {j!r}, not an integer action index")
            j = int(j)
            if not 0 <= j < n_dims:
                raise ValueError(f"{key}: index {j} in group {i} is out of range; the action has {n_dims} "
                                 f"dims (indices 0..{n_dims - 1})")
            if j in seen:
                raise ValueError(f"{key}: index {j} appears more than once (in group {seen[j]} and again in group {i}); "
                                 f"each action index must appear exactly once")
            seen[j] = i
            out.append(j)
        groups.append(out)
    missing = [j for j in range(n_dims) if j not in seen]
    if missing:
        raise ValueError(f"{key}: action indices {missing} are in no group; each of the {n_dims} "
                         f"indices must appear exactly once")
    return groups


def check_obs_slices(obs_slices: Any, n_agents: int, obs_dim: int) -> list[list[int]] | None:
    """The per-agent observation indices; a one-line ``env_args.obs_slices`` error if malformed."""
    key = "env_args.obs_slices"
    if obs_slices is None:
        return None
    if not isinstance(obs_slices, (list, tuple)) or len(obs_slices) != n_agents:
        n = len(obs_slices) if isinstance(obs_slices, (list, tuple)) else obs_slices
        raise ValueError(f"{key}: expected one list of observation indices per agent ({n_agents}), got {n!r}")
    out = []
    for i, s in enumerate(obs_slices):
        if not isinstance(s, (list, tuple)) or not s:
            raise ValueError(f"{key}: agent {i} needs a non-empty list of observation indices, got {s!r}")
        for j in s:
            if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 0 <= int(j) < obs_dim:
                raise ValueError(f"{key}: agent {i} holds {j!r}, not an observation index in 0..{obs_dim - 1}")
        out.append([int(j) for j in s])
    return out


@envs.register("gym_split")
class GymSplitEnv(MultiAgentEnv):
    """A Gymnasium Box-action env whose action dims are split among agents (see the module doc)."""

    action_types = ("continuous",)
    ARGS = ("id", "partition", "obs_slices", "kwargs", "max_episode_steps", "render_mode")

    def __init__(self, id: str = "HalfCheetah-v5", partition: str | int | Sequence[Sequence[int]] | None = None,  # noqa: A002
                 obs_slices: str | Sequence[Sequence[int]] | None = None, kwargs: Mapping[str, Any] | None = None,
                 max_episode_steps: int = 0, render_mode: str | None = "", **unknown: Any) -> None:
        check_env_args("gym_split", unknown, self.ARGS)
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 0:
            raise ValueError(f"env_args.max_episode_steps: must be 0 (the env's own limit) or >= 1, "
                             f"got {max_episode_steps!r}")
        if render_mode is not None and not isinstance(render_mode, str):
            raise ValueError(f"env_args.render_mode: expected a string ('' or e.g. 'rgb_array'), got {render_mode!r}")
        self.id = id
        self.render_mode = render_mode or None
        self._env = make_gym_env(id, kwargs, int(max_episode_steps), self.render_mode)
        try:
            self._setup(partition, obs_slices, int(max_episode_steps))
        except Exception:
            self._env.close()
            raise

    def _setup(self, partition: Any, obs_slices: Any, max_episode_steps: int) -> None:
        env, spaces = self._env, gymnasium.spaces
        space = env.action_space
        if not isinstance(space, spaces.Box):
            raise ValueError(f"env_args.id: {self.id} has a {type(space).__name__} action space; "
                             f"gym_split needs a Box (continuous) action")
        self._act_shape, self._act_dtype = space.shape, space.dtype
        low = np.asarray(space.low, dtype=np.float64).ravel()
        high = np.asarray(space.high, dtype=np.float64).ravel()
        n_dims = low.size
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise ValueError(f"env_args.id: {self.id}'s action bounds are not all finite; gym_split needs bounded dims")

        self.partition = resolve_partition(partition, n_dims, env, self.id)
        self.n_agents = len(self.partition)
        self._act_dims = [len(g) for g in self.partition]
        self.n_actions = max(self._act_dims)
        # global_action[_act_global] = actions[_act_agent, _act_slot]
        self._act_agent = np.array([i for i, g in enumerate(self.partition) for _ in g], dtype=np.int64)
        self._act_slot = np.array([k for g in self.partition for k in range(len(g))], dtype=np.int64)
        self._act_global = np.array([j for g in self.partition for j in g], dtype=np.int64)

        self.rescaled = not (np.all(low == low[0]) and np.all(high == high[0]))
        if self.rescaled:
            self._low, self._half = low, (high - low) / 2.0
            a_low, a_high = (-1.0,) * self.n_actions, (1.0,) * self.n_actions
        else:
            a_low, a_high = (float(low[0]),) * self.n_actions, (float(high[0]),) * self.n_actions

        self._obs_space = env.observation_space
        self.state_shape = int(spaces.flatdim(self._obs_space))
        if obs_slices == "auto":
            obs_slices = body_partition.joint_obs_slices(env, self.partition)
        self.obs_slices = check_obs_slices(obs_slices, self.n_agents, self.state_shape)
        self.obs_shape = self.state_shape if self.obs_slices is None else max(len(s) for s in self.obs_slices)

        limit = max_episode_steps or (env.spec.max_episode_steps if env.spec is not None else None)
        if not limit:
            raise ValueError(f"env_args.max_episode_steps: {self.id} has no time limit of its own; set one >= 1")
        self.episode_limit = int(limit)
        self._info = EnvInfo(self.n_agents, self.obs_shape, self.state_shape, self.episode_limit,
                             "continuous", self.n_actions, a_low, a_high)
        self._state: np.ndarray | None = None
        self._obs: np.ndarray | None = None

    @classmethod
    def from_args(cls, env_args: Mapping[str, Any]) -> "GymSplitEnv":
        check_env_args("gym_split", env_args, cls.ARGS)
        return cls(**env_args)

    # ---------------------------------------------------------------- actions
    def global_action(self, actions: Sequence | np.ndarray) -> np.ndarray:
        """The env's action (its own shape and dtype) for per-agent ``actions`` ((n_agents, >= own dims))."""
        if isinstance(actions, np.ndarray) and actions.ndim == 2:
            a = actions
        elif isinstance(actions, np.ndarray) and actions.size == self.n_agents * self.n_actions:
            a = actions.reshape(self.n_agents, self.n_actions)  # agent-major joint vector
        else:  # a list of per-agent vectors, possibly of different lengths
            if len(actions) != self.n_agents:
                raise ValueError(f"actions: expected {self.n_agents} agents, got {len(actions)}")
            a = np.zeros((self.n_agents, self.n_actions), dtype=np.float64)
            for i, ai in enumerate(actions):
                ai = np.ravel(np.asarray(ai, dtype=np.float64))
                a[i, :min(len(ai), self.n_actions)] = ai[:self.n_actions]
        if a.shape[0] != self.n_agents or a.shape[1] < self.n_actions:
            raise ValueError(f"actions: expected shape ({self.n_agents}, {self.n_actions}), got {a.shape}")
        out = np.empty(len(self._act_global), dtype=np.float64)
        out[self._act_global] = a[self._act_agent, self._act_slot]
        if self.rescaled:
            out = self._low + (out + 1.0) * self._half
        return out.astype(self._act_dtype, copy=False).reshape(self._act_shape)

    def agent_actions(self, env_action: Sequence | np.ndarray) -> np.ndarray:
        """The (n_agents, n_actions) per-agent actions that give the env's action ``env_action``
        (inverse of :meth:`global_action`; padded entries 0)."""
        g = np.asarray(env_action, dtype=np.float64).ravel()
        if self.rescaled:
            g = (g - self._low) / np.where(self._half > 0, self._half, 1.0) - 1.0
        a = np.zeros((self.n_agents, self.n_actions), dtype=np.float64)
        a[self._act_agent, self._act_slot] = g[self._act_global]
        return a

    # ---------------------------------------------------------------- episode
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        obs, _ = self._env.reset(seed=seed)
        self._set_obs(obs)
        return self.get_obs(), self.get_state()

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self._env.step(self.global_action(actions))
        self._set_obs(obs)
        return float(reward), bool(terminated), bool(truncated), dict(info)

    def _set_obs(self, obs: Any) -> None:
        self._state = np.asarray(gymnasium.spaces.flatten(self._obs_space, obs), dtype=np.float32)
        self._obs = None

    def get_obs(self) -> np.ndarray:
        if self._obs is None:
            s = self._state
            if self.obs_slices is None:
                self._obs = np.repeat(s[None], self.n_agents, axis=0)
            else:
                self._obs = np.zeros((self.n_agents, self.obs_shape), dtype=np.float32)
                for i, idx in enumerate(self.obs_slices):
                    self._obs[i, :len(idx)] = s[idx]
        return self._obs.copy()

    def get_state(self) -> np.ndarray:
        if self._state is None:
            raise RuntimeError("gym_split: call reset() first")
        return self._state.copy()

    def get_env_info(self) -> EnvInfo:
        return self._info

    @property
    def action_dims(self) -> list[int]:
        """Each agent's own action dims (the first ``action_dims[i]`` entries are used)."""
        return list(self._act_dims)

    # ------------------------------------------------------------------ misc
    def render(self) -> np.ndarray:
        """The env's ``render()`` as an RGB frame (needs ``render_mode='rgb_array'``): a MuJoCo env
        through the off-screen GL back end ``headless.use_offscreen_gl`` chooses, any other (e.g.
        classic control's pygame drawing) with ``SDL_VIDEODRIVER=dummy``."""
        if self.render_mode is None:
            raise RuntimeError("gym_split: built without a render mode; set env_args.render_mode=rgb_array")
        who = f"gym_split {self.id}"
        mujoco_env = sys.modules.get("gymnasium.envs.mujoco.mujoco_env")  # imported iff a MuJoCo env was made
        if mujoco_env is not None and isinstance(self._env.unwrapped, mujoco_env.MujocoEnv):
            use_offscreen_gl()
            return rgb_frame(self._env.render(), who)
        return pygame_frame(self._env.render, who)

    def rng_state(self) -> dict:
        return {"np_random": generator_state(self._env.unwrapped.np_random)}

    def set_rng_state(self, state: Mapping[str, Any]) -> None:
        set_generator_state(self._env.unwrapped.np_random, state["np_random"])

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None  # type: ignore[assignment]
