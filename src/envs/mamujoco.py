"""MaMuJoCo (Gymnasium-Robotics ``mamujoco_v1``) adapter: ManySegmentSwimmer, Ant, ... (SPEC §2.2-2.3).

The single-agent Gymnasium MuJoCo env is built here exactly as the library builds it
(``gymnasium.make("<Base>-v5", xml_file=..., max_episode_steps=..., render_mode=...)``) and
handed to ``mamujoco_v1.parallel_env(..., gym_env=...)``. For the ManySegment scenarios the
generated XML goes to a private temp file (the library writes and deletes one fixed file inside
site-packages, which races when several processes build envs at once); the file is removed as
soon as MuJoCo has loaded the model.

Observations are the library's per-agent observations (optionally followed by the root joint's
qpos/qvel, ``add_root_obs``), zero-padded to the largest agent's size. The state is the
library's ``state()`` (the single-agent observation). Actions are one (n_agents, n_actions)
array; an agent with fewer action dims than ``n_actions`` ignores the trailing entries. Actions
are passed through unclipped, as the library does (MuJoCo clamps the controls; the control cost
of the reward sees the raw values).
"""
from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from types import ModuleType
from typing import Any, Mapping, Sequence

import gymnasium
import numpy as np

from ..registry import envs
from .base import EnvInfo, MultiAgentEnv, check_env_args, generator_state, set_generator_state
from .headless import rgb_frame, use_offscreen_gl

# Scenarios whose base env the library makes with gymnasium.make(f"{scenario}-v5")
_GYM_SCENARIOS = ("Ant", "HalfCheetah", "Hopper", "HumanoidStandup", "Humanoid", "Reacher", "Swimmer",
                  "Pusher", "Walker2d", "InvertedPendulum", "InvertedDoublePendulum")
# ManySegment scenario -> (gymnasium base env, asset generator module name)
_MANY_SEGMENT = {"ManySegmentSwimmer": ("Swimmer-v5", "many_segment_swimmer"),
                 "ManySegmentAnt": ("Ant-v5", "many_segment_ant")}


def import_robotics() -> ModuleType:
    """``gymnasium_robotics``, imported without the notice it prints to stderr on import (a
    ``farama_notifications`` message about the Adroit envs' rewards, not about MaMuJoCo), which
    would otherwise come before every MaMuJoCo error message and in every env worker. The
    notice is a ``print``, not a ``warnings.warn``, so a warnings filter cannot drop it: stderr
    is captured during the import and written back without that one message."""
    if "gymnasium_robotics" in sys.modules:
        return sys.modules["gymnasium_robotics"]
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured):
            import gymnasium_robotics
    finally:
        text = captured.getvalue()
        try:
            from farama_notifications import notifications

            robotics = sys.modules.get("gymnasium_robotics")
            notice = notifications.get("gymnasium_robotics", {}).get(getattr(robotics, "__version__", None))
        except Exception:  # no notifications package: the library printed none
            notice = None
        if notice:
            text = text.replace(f"{notice}\n", "", 1)
        sys.stderr.write(text)
    return gymnasium_robotics


def _n_segments(agent_conf: str | None) -> int:
    """Total segments of an "AxB" agent_conf (A agents x B segments), as the library computes it."""
    try:
        a, b = str(agent_conf).split("x")[:2]
        return int(a) * int(b)
    except (ValueError, TypeError):
        raise ValueError(f"env_args.agent_conf: expected 'AxB' (e.g. '2x2'), got {agent_conf!r}") from None


def make_base_env(scenario: str, agent_conf: str | None, max_episode_steps: int,
                  render_mode: str | None = "rgb_array") -> gymnasium.Env:
    """The single-agent env the library would build for ``scenario``, with a private XML file."""
    if scenario in _GYM_SCENARIOS:
        return gymnasium.make(f"{scenario}-v5", max_episode_steps=max_episode_steps, render_mode=render_mode)
    if scenario in _MANY_SEGMENT:
        import importlib

        import_robotics()
        base_id, module = _MANY_SEGMENT[scenario]
        gen = importlib.import_module(f"gymnasium_robotics.envs.multiagent_mujoco.{module}")
        n_segs = _n_segments(agent_conf)
        fd, path = tempfile.mkstemp(prefix=f"decomarl_{module}_{n_segs}_", suffix=".xml")
        os.close(fd)
        try:
            gen.gen_asset(n_segs=n_segs, asset_path=path)
            return gymnasium.make(base_id, xml_file=path, max_episode_steps=max_episode_steps,
                                  render_mode=render_mode)
        finally:
            os.remove(path)  # the model is compiled in memory; MuJoCo no longer needs the file
    if scenario == "CoupledHalfCheetah":
        from gymnasium.wrappers import TimeLimit

        import_robotics()
        from gymnasium_robotics.envs.multiagent_mujoco.coupled_half_cheetah import CoupledHalfCheetahEnv

        return TimeLimit(CoupledHalfCheetahEnv(render_mode), max_episode_steps=max_episode_steps)
    raise ValueError(f"env_args.scenario: unknown MaMuJoCo scenario {scenario!r}; known: "
                     f"{', '.join(sorted((*_GYM_SCENARIOS, *_MANY_SEGMENT, 'CoupledHalfCheetah')))}")


def root_indices(mj_env: Any) -> tuple[np.ndarray, np.ndarray]:
    """qpos and qvel indices of the joints no actuator drives (Swimmer's sliders and root hinge,
    Ant's free torso joint), minus the x/y position the single-agent observation leaves out."""
    import mujoco

    model = mj_env.model
    actuated = {int(j) for j, t in zip(model.actuator_trnid[:, 0], model.actuator_trntype)
                if t == mujoco.mjtTrn.mjTRN_JOINT}
    sizes = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3)}
    qpos: list[int] = []
    qvel: list[int] = []
    for j in range(model.njnt):
        if j in actuated:
            continue
        nq, nv = sizes.get(int(model.jnt_type[j]), (1, 1))
        qpos += range(model.jnt_qposadr[j], model.jnt_qposadr[j] + nq)
        qvel += range(model.jnt_dofadr[j], model.jnt_dofadr[j] + nv)
    if getattr(mj_env, "_exclude_current_positions_from_observation", False):
        qpos = [i for i in qpos if i >= 2]
    return np.array(qpos, dtype=np.int64), np.array(qvel, dtype=np.int64)


@envs.register("mamujoco")
class MaMuJoCoEnv(MultiAgentEnv):
    """A Gymnasium-Robotics MaMuJoCo task with shared reward and continuous per-agent actions.

    env_args: ``scenario`` ("ManySegmentSwimmer", "Ant", "ManySegmentAnt", any gymnasium
    MuJoCo v5 name, "CoupledHalfCheetah"), ``agent_conf`` ("2x2", "10x2", "2x4", "4x2", ...),
    ``agent_obsk`` (default 0 for every scenario; the library's own default is 1),
    ``local_categories`` / ``global_categories`` (None: library defaults), ``add_root_obs``
    (append the unactuated root joint's qpos without x/y, and its qvel, to every agent's
    observation: 4 values for Swimmer, 11 for Ant; note Ant's default global categories already
    hold the same torso values, so there they appear twice), ``max_episode_steps`` (default 1000;
    a time-limit end is ``truncated``, Ant's unhealthy end ``terminated``).
    ``action_low/high`` are the first agent's bounds padded with -1/1 (all MaMuJoCo bounds are
    [-1, 1]).
    """

    action_types = ("continuous",)
    ARGS = ("scenario", "agent_conf", "agent_obsk", "local_categories", "global_categories",
            "add_root_obs", "max_episode_steps")

    def __init__(self, scenario: str = "ManySegmentSwimmer", agent_conf: str | None = "2x2",
                 agent_obsk: int | None = 0, local_categories: list[list[str]] | None = None,
                 global_categories: Sequence[str] | None = None, add_root_obs: bool = False,
                 max_episode_steps: int = 1000, **unknown: Any) -> None:
        check_env_args("mamujoco", unknown, self.ARGS)
        mamujoco_v1 = import_robotics().mamujoco_v1

        if int(max_episode_steps) < 1:
            raise ValueError(f"env_args.max_episode_steps: must be >= 1, got {max_episode_steps}")
        self.scenario = scenario
        self.max_episode_steps = int(max_episode_steps)
        self.add_root_obs = bool(add_root_obs)
        base = make_base_env(scenario, agent_conf, self.max_episode_steps)
        try:
            self._ma = mamujoco_v1.parallel_env(
                scenario, agent_conf, agent_obsk=agent_obsk, agent_factorization=None,
                local_categories=local_categories,
                global_categories=None if global_categories is None else tuple(global_categories),
                gym_env=base)
        except Exception:
            base.close()
            raise
        self._base = self._ma.single_agent_env  # TimeLimit(...(MujocoEnv))
        self._mj = self._base.unwrapped
        agents = self._ma.possible_agents
        self.n_agents = len(agents)

        # action map: global_action[_act_global] = actions[_act_agent, _act_slot]
        parts = self._ma.agent_action_partitions
        self._act_dims = [len(p) for p in parts]
        self.n_actions = max(self._act_dims)
        self._act_agent = np.array([i for i, p in enumerate(parts) for _ in p], dtype=np.int64)
        self._act_slot = np.array([k for p in parts for k in range(len(p))], dtype=np.int64)
        self._act_global = np.array([n.act_ids for p in parts for n in p], dtype=np.int64)
        n_global = int(self._base.action_space.shape[0])
        if sorted(self._act_global.tolist()) != list(range(n_global)):
            raise ValueError(f"{scenario} {agent_conf}: agents do not cover each of the {n_global} action dims once")

        self._root_qpos, self._root_qvel = root_indices(self._mj)
        n_root = (len(self._root_qpos) + len(self._root_qvel)) if self.add_root_obs else 0
        self._obs_dims = [int(self._ma.observation_space(a).shape[0]) + n_root for a in agents]
        self.obs_shape = max(self._obs_dims)
        self.state_shape = int(self._base.observation_space.shape[0])

        space = self._ma.action_space(agents[0])
        pad = self.n_actions - space.shape[0]
        self._info = EnvInfo(
            n_agents=self.n_agents, obs_shape=self.obs_shape, state_shape=self.state_shape,
            episode_limit=self.max_episode_steps, action_type="continuous", n_actions=self.n_actions,
            action_low=tuple(float(x) for x in space.low) + (-1.0,) * pad,  # first agent's, padded
            action_high=tuple(float(x) for x in space.high) + (1.0,) * pad)
        self._obs: np.ndarray | None = None
        self._state: np.ndarray | None = None
        self._gl_checked = False

    @classmethod
    def from_args(cls, env_args: Mapping[str, Any]) -> "MaMuJoCoEnv":
        check_env_args("mamujoco", env_args, cls.ARGS)
        return cls(**env_args)

    # ---------------------------------------------------------------- episode
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        state, _ = self._base.reset(seed=seed)
        self._state = np.asarray(state, dtype=np.float32)
        self._obs = None
        return self.get_obs(), self.get_state()

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]:
        state, reward, terminated, truncated, info = self._base.step(self.global_action(actions))
        self._state = np.asarray(state, dtype=np.float32)  # == the library's state()
        self._obs = None
        return float(reward), bool(terminated), bool(truncated), dict(info)

    def global_action(self, actions: Sequence | np.ndarray) -> np.ndarray:
        """The single-agent action vector for per-agent ``actions`` ((n_agents, >= own dims))."""
        if isinstance(actions, np.ndarray) and actions.ndim == 2:
            a = actions
        else:  # a list of per-agent vectors, possibly of different lengths
            a = np.zeros((self.n_agents, self.n_actions), dtype=np.float64)
            if len(actions) != self.n_agents:
                raise ValueError(f"actions: expected {self.n_agents} agents, got {len(actions)}")
            for i, ai in enumerate(actions):
                ai = np.ravel(np.asarray(ai, dtype=np.float64))
                a[i, :min(len(ai), self.n_actions)] = ai[:self.n_actions]
        if a.shape[0] != self.n_agents or a.shape[1] < self.n_actions:
            raise ValueError(f"actions: expected shape ({self.n_agents}, {self.n_actions}), got {a.shape}")
        out = np.empty(len(self._act_global), dtype=np.float64)
        out[self._act_global] = a[self._act_agent, self._act_slot]
        return out

    # ----------------------------------------------------------- observations
    def get_obs(self) -> np.ndarray:
        if self._obs is None:
            obs = np.zeros((self.n_agents, self.obs_shape), dtype=np.float32)
            if self.add_root_obs:
                data = self._mj.data
                root = np.concatenate([data.qpos[self._root_qpos], data.qvel[self._root_qvel]])
            for i in range(self.n_agents):
                o = self._ma._get_obs_agent(i)  # what the library's step() returns for agent i
                if self.add_root_obs:
                    o = np.concatenate([o, root])
                obs[i, :len(o)] = o
            self._obs = obs
        return self._obs.copy()

    def get_state(self) -> np.ndarray:
        if self._state is None:
            self._state = np.asarray(self._ma.state(), dtype=np.float32)
        return self._state.copy()

    def get_env_info(self) -> EnvInfo:
        return self._info

    @property
    def obs_dims(self) -> list[int]:
        """Each agent's unpadded observation size."""
        return list(self._obs_dims)

    @property
    def action_dims(self) -> list[int]:
        """Each agent's own action dims (the first ``action_dims[i]`` entries are used)."""
        return list(self._act_dims)

    # ------------------------------------------------------------------ misc
    def render(self) -> np.ndarray:
        """An RGB frame (480 x 480 by default). The base env is made with ``render_mode='rgb_array'``,
        but MuJoCo's GL context is only created here, on the first call, with the off-screen back end
        ``headless.use_offscreen_gl`` chooses (EGL, else OSMesa; without one, ``RenderUnavailable``)."""
        if not self._gl_checked:
            use_offscreen_gl()
            self._gl_checked = True
        return rgb_frame(self._base.render(), f"mamujoco {self.scenario}")

    def rng_state(self) -> dict:
        """The base MuJoCo env's generator (its reset noise); ``np_random`` reaches it through the wrappers."""
        return generator_state(self._base.unwrapped.np_random)

    def set_rng_state(self, state: dict) -> None:
        set_generator_state(self._base.unwrapped.np_random, state)

    def close(self) -> None:
        if self._base is not None:
            self._base.close()
            self._base = None  # type: ignore[assignment]
