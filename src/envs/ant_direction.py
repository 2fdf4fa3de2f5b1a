"""Ant that walks right or left, told by a flag (SPEC §2.3, thesis §7.5).

The MaMuJoCo Ant (``mamujoco`` adapter, scenario ``Ant``) with:

* a direction flag as the last entry of every agent's observation and of the state:
  ``1.0`` = right (+x), ``0.0`` = left (-x);
* ``direction: alternate``: episode ``k`` of this env goes right when ``k`` is even, left when it
  is odd. A seeded reset numbers its episode with the seed and the next unseeded resets count on
  from there, so every test episode (fixed seeds) has the same direction at every test, and a
  round of ``batch_size_run`` training envs (seeds ``seed + i``) walks both ways
  (``episode_numbering: count``: each env counts its resets from 0 whatever the seed, and
  ``first_direction: left`` makes even episodes go left: the thesis's env). ``right`` /
  ``left``: every episode goes that way (e.g. to evaluate one direction);
* the reward of the direction the agents are shown: the Ant's reward (alive bonus + forward
  velocity - control and contact costs) with the forward term along the flagged direction.

``rotate: true`` (training, the thesis's trick): on left episodes the agents see and drive the
robot turned by 180° about the vertical axis, legs 1 <-> 3 and 2 <-> 4 relabelled (the thesis's
Figure 51: the agent of legs 1, 2 gets legs 3, 4 and the other way round), the torso's x/y linear
and angular velocities reversed and its orientation rotated. The physical robot walks right and
earns the Ant's own reward, which is the reward for walking left of the robot the agents see, so
a policy learns both directions with the original reward. ``rotate: false`` (evaluation): the
agents see and drive the robot as it is, and a left episode rewards walking to -x: the forward
term changes sign (``left_reward: forward``) or the whole reward does (``whole``: alive bonus and
costs too, as the thesis's test episodes). ``test_env_args`` (a run key) sets these for the test
episodes alone, e.g. ``{rotate: false, left_reward: whole}`` as the thesis tested.

``mirror`` picks the turned robot: ``exact`` (default) is the rotation as the physics sees it:
every hinge's position, velocity and torque moves to its image hinge, with the sign flipped where
the image hinge's axis points the other way (the ankles: ankle_1's axis (-1, 1, 0) turns into
(1, -1, 0), minus ankle_3's), the contact forces move to the image bodies and turn with them, and
the orientation quaternion is conjugated by the half turn (its x and y parts change sign). The
turned state is then a state the Ant can be in, and a left episode with the rotation steps
exactly as the mirror image of a left episode without it (tests/test_ant_direction.py). ``thesis``
is the thesis's code: hinges relabelled with no sign change and the quaternion multiplied by the
half turn on the right (q ⊗ z180); the agents then see ankle angles outside the joint ranges
(ankle_1 is in [30°, 70°], ankle_3 in [-70°, -30°]), which a left episode without the rotation
never shows them.

The single-agent action order (``split_single_action``, for the single-agent view) is MuJoCo's
actuator order [hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3] (thesis eq. 55).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Sequence

import numpy as np

from ..registry import envs
from .base import check_env_args, generator_state, set_generator_state
from .mamujoco import MaMuJoCoEnv, import_robotics

RIGHT, LEFT = 1.0, 0.0  # flag values (as in the thesis's code)
DIRECTIONS = ("alternate", "right", "left")
LEFT_REWARDS = ("forward", "whole")  # what a left episode without the rotation negates
NUMBERINGS = ("seed", "count")  # how ``alternate`` numbers an episode
MIRRORS = ("exact", "thesis")
AGENT_CONFS = ("2x4", "2x4d", "4x2")
#: observation categories the mirror can turn (MuJoCo data fields; cinert is not supported)
LOCAL_CATEGORIES = ("qpos", "qvel", "qfrc_actuator", "cfrc_ext", "cvel")
GLOBAL_CATEGORIES = ("qpos", "qvel")
#: leg i of the Ant turned by 180° about z lands where leg ROTATED_LEG[i] is
ROTATED_LEG = {1: 3, 2: 4, 3: 1, 4: 2}
_HALF_TURN_3 = np.array([-1.0, -1.0, 1.0])  # a 3-vector (or pseudovector) turned by 180° about z
_HALF_TURN_6 = np.tile(_HALF_TURN_3, 2)  # a 6-vector (rotational, translational) of MuJoCo


class MirroredData:
    """The MuJoCo data fields the observations read, for the robot turned by 180° about z."""

    def __init__(self, qpos: np.ndarray, qvel: np.ndarray, cfrc_ext: np.ndarray, cvel: np.ndarray,
                 qfrc_actuator: np.ndarray) -> None:
        self.qpos, self.qvel, self.cfrc_ext, self.cvel, self.qfrc_actuator = qpos, qvel, cfrc_ext, cvel, qfrc_actuator


class AntMirror:
    """The half turn about the vertical axis that maps the Ant onto itself (legs 1 <-> 3, 2 <-> 4),
    as signed permutations of qpos, qvel, bodies and actuators, read from the MuJoCo model.
    ``thesis``: the thesis's version (no hinge signs, quaternion q ⊗ z180)."""

    def __init__(self, model: Any, thesis: bool = False) -> None:
        import mujoco

        self.thesis = thesis
        self.q_index, self.q_sign = np.arange(model.nq), np.ones(model.nq)
        self.v_index, self.v_sign = np.arange(model.nv), np.ones(model.nv)
        self.body_index = np.arange(model.nbody)
        joint_of = {model.joint(j).name: j for j in range(model.njnt)}
        for leg, image in ROTATED_LEG.items():
            for part in ("hip", "ankle"):
                j, k = joint_of[f"{part}_{leg}"], joint_of[f"{part}_{image}"]
                # the axis of hinge j after the half turn is +-(axis of hinge k)
                dot = float(np.dot(_HALF_TURN_3 * model.jnt_axis[j], model.jnt_axis[k]))
                if abs(abs(dot) - 1.0) > 1e-6:
                    raise ValueError(f"Ant model: {part}_{leg} does not turn onto {part}_{image} (axis dot {dot:.3f})")
                sign = 1.0 if thesis else float(np.sign(dot))
                self.q_index[model.jnt_qposadr[j]], self.q_sign[model.jnt_qposadr[j]] = model.jnt_qposadr[k], sign
                self.v_index[model.jnt_dofadr[j]], self.v_sign[model.jnt_dofadr[j]] = model.jnt_dofadr[k], sign
                self.body_index[model.jnt_bodyid[j]] = model.jnt_bodyid[k]
            hip, hip_image = (model.jnt_bodyid[joint_of[f"hip_{n}"]] for n in (leg, image))
            self.body_index[model.body_parentid[hip]] = model.body_parentid[hip_image]  # the leg's root body
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if len(free) != 1:
            raise ValueError(f"Ant model: expected one free (torso) joint, found {len(free)}")
        self._quat = int(model.jnt_qposadr[free[0]]) + 3
        q0, v0 = int(model.jnt_qposadr[free[0]]), int(model.jnt_dofadr[free[0]])
        self.q_sign[q0:q0 + 3] = _HALF_TURN_3  # position (world frame)
        self.v_sign[v0:v0 + 6] = _HALF_TURN_6  # linear (world) and angular (torso frame) velocity
        # the turned robot's actuator k is the physical actuator of its joint's image, with that sign
        dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]  # the dof each actuator drives
        actuator_of = {int(d): k for k, d in enumerate(dofs)}
        self.u_index = np.array([actuator_of[int(self.v_index[d])] for d in dofs])
        self.u_sign = self.v_sign[dofs]

    def quaternion(self, q: np.ndarray) -> np.ndarray:
        """The torso orientation (w, x, y, z) of the turned robot."""
        w, x, y, z = q
        if self.thesis:
            return np.array([-z, y, -x, w])  # q ⊗ (0, 0, 0, 1), the thesis's mju_mulQuat(q, z180)
        return np.array([w, -x, -y, z])  # z180 ⊗ q ⊗ z180⁻¹: the rotation axis turned, the angle kept

    def data(self, data: Any) -> MirroredData:
        """What the turned robot's ``MjData`` would hold (for the fields the observations read)."""
        qpos = self.q_sign * data.qpos[self.q_index]
        qpos[self._quat:self._quat + 4] = self.quaternion(data.qpos[self._quat:self._quat + 4])
        return MirroredData(qpos=qpos, qvel=self.v_sign * data.qvel[self.v_index],
                            cfrc_ext=_HALF_TURN_6 * data.cfrc_ext[self.body_index],
                            cvel=_HALF_TURN_6 * data.cvel[self.body_index],
                            qfrc_actuator=self.v_sign * data.qfrc_actuator[self.v_index])

    def action(self, u: np.ndarray) -> np.ndarray:
        """The physical robot's controls for controls ``u`` of the turned robot (actuator order)."""
        out = np.empty_like(u)
        out[self.u_index] = self.u_sign * u
        return out


def _check_categories(key: str, value: Any, allowed: Sequence[str], nested: bool) -> None:
    if value is None:
        return
    groups = value if nested else [value]
    if not isinstance(value, (list, tuple)) or not all(isinstance(g, (list, tuple)) for g in groups):
        shape = "a list of lists of" if nested else "a list of"
        raise ValueError(f"env_args.{key}: expected {shape} category names (or null), got {value!r}")
    for g in groups:
        for c in g:
            if c not in allowed:
                raise ValueError(f"env_args.{key}: {c!r} cannot be mirrored for the left episodes; "
                                 f"use {', '.join(allowed)}")


@envs.register("ant_direction")
class AntDirectionEnv(MaMuJoCoEnv):
    """The Ant walking the way a flag says (module docstring). env_args: those of ``mamujoco``
    without ``scenario`` (always Ant; ``agent_conf`` 2x4, 2x4d or 4x2), plus ``direction``
    (alternate, right, left), ``rotate`` (bool) and ``mirror`` (exact, thesis)."""

    ARGS = ("agent_conf", "agent_obsk", "local_categories", "global_categories", "add_root_obs",
            "max_episode_steps", "direction", "rotate", "mirror", "left_reward", "episode_numbering",
            "first_direction")

    def __init__(self, agent_conf: str = "2x4", agent_obsk: int | None = 0,
                 local_categories: list[list[str]] | None = None, global_categories: Sequence[str] | None = None,
                 add_root_obs: bool = False, max_episode_steps: int = 1000, direction: str = "alternate",
                 rotate: bool = True, mirror: str = "exact", left_reward: str = "forward",
                 episode_numbering: str = "seed", first_direction: str = "right", **unknown: Any) -> None:
        check_env_args("ant_direction", unknown, self.ARGS)
        if agent_conf not in AGENT_CONFS:
            raise ValueError(f"env_args.agent_conf: must be one of {', '.join(AGENT_CONFS)}, got {agent_conf!r}")
        for key, value, allowed in (("direction", direction, DIRECTIONS), ("mirror", mirror, MIRRORS),
                                    ("left_reward", left_reward, LEFT_REWARDS),
                                    ("episode_numbering", episode_numbering, NUMBERINGS),
                                    ("first_direction", first_direction, ("right", "left"))):
            if value not in allowed:
                raise ValueError(f"env_args.{key}: must be one of {', '.join(allowed)}, got {value!r}")
        if not isinstance(rotate, bool):
            raise ValueError(f"env_args.rotate: expected a bool (True/False), got {type(rotate).__name__} {rotate!r}")
        if agent_obsk is not None and (isinstance(agent_obsk, bool) or not isinstance(agent_obsk, int) or agent_obsk < 0):
            raise ValueError(f"env_args.agent_obsk: expected an int >= 0 or null, got {agent_obsk!r}")
        _check_categories("local_categories", local_categories, LOCAL_CATEGORIES, nested=True)
        _check_categories("global_categories", global_categories, GLOBAL_CATEGORIES, nested=False)
        super().__init__(scenario="Ant", agent_conf=agent_conf, agent_obsk=agent_obsk,
                         local_categories=local_categories, global_categories=global_categories,
                         add_root_obs=add_root_obs, max_episode_steps=max_episode_steps)
        import_robotics()
        from gymnasium_robotics.envs.multiagent_mujoco.obsk import build_obs

        self._build_obs = build_obs
        self.direction, self.rotate, self.mirror, self.left_reward = direction, rotate, mirror, left_reward
        self.numbering, self.left_first = episode_numbering, first_direction == "left"
        self._mirror = AntMirror(self._mj.model, thesis=mirror == "thesis")
        if len(set(self._obs_dims)) != 1:
            raise ValueError(f"env_args: the agents' observations differ in size ({self._obs_dims}); "
                             f"the direction flag needs one size")
        self.obs_shape += 1
        self.state_shape += 1
        self._info = dataclasses.replace(self._info, obs_shape=self.obs_shape, state_shape=self.state_shape)
        self._episode = -1  # the number of the current episode (the first unseeded reset makes it 0)
        self._left = self._turned = False
        self._view: Any = None

    @classmethod
    def from_args(cls, env_args: Mapping[str, Any]) -> "AntDirectionEnv":
        check_env_args("ant_direction", env_args, cls.ARGS)
        return cls(**env_args)

    # ---------------------------------------------------------------- episode
    @property
    def left(self) -> bool:
        """Whether the current episode goes left."""
        return self._left

    @property
    def turned(self) -> bool:
        """Whether the agents see and drive the turned robot in the current episode."""
        return self._turned

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        self._episode = int(seed) if seed is not None and self.numbering == "seed" else self._episode + 1
        odd = self._episode % 2 == 1
        self._left = self.direction == "left" or (self.direction == "alternate" and odd != self.left_first)
        self._turned = self._left and self.rotate
        self._base.reset(seed=seed)
        self._view = self._obs = self._state = None
        return self.get_obs(), self.get_state()

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]:
        u = self.global_action(actions)  # the controls of the robot the agents drive
        if self._turned:
            u = self._mirror.action(u)
        _, reward, terminated, truncated, info = self._base.step(u)
        if self._left and not self._turned:  # walking to -x is what earns the forward term
            # forward: only the forward term changes sign; whole: the whole reward does (the
            # thesis's test episodes: alive bonus and costs too)
            reward = -reward if self.left_reward == "whole" else reward - 2.0 * float(info["reward_forward"])
        self._view = self._obs = self._state = None
        return float(reward), bool(terminated), bool(truncated), dict(info)

    def split_single_action(self, action: Sequence | np.ndarray) -> np.ndarray:
        """Per-agent actions ``(n_agents, n_actions)`` for one action in MuJoCo's actuator order
        [hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3]: the inverse of
        ``global_action`` (the single-agent view's action order)."""
        a = np.ravel(np.asarray(action, dtype=np.float64))
        if a.shape[0] != len(self._act_global):
            raise ValueError(f"action: expected {len(self._act_global)} values, got {a.shape[0]}")
        out = np.zeros((self.n_agents, self.n_actions), dtype=np.float64)
        out[self._act_agent, self._act_slot] = a[self._act_global]
        return out

    # ----------------------------------------------------------- observations
    def _data(self) -> Any:
        """MuJoCo's data of the robot the agents see (the turned robot's, on turned episodes)."""
        if self._view is None:
            self._view = self._mirror.data(self._mj.data) if self._turned else self._mj.data
        return self._view

    def _flag(self) -> float:
        return LEFT if self._left else RIGHT

    def _state_of(self, data: Any) -> np.ndarray:
        """The Ant-v5 observation (the library's state) computed from ``data``."""
        mj = self._mj
        parts = [data.qpos[2:] if mj._exclude_current_positions_from_observation else data.qpos, data.qvel]
        if mj._include_cfrc_ext_in_observation:
            lo, hi = mj._contact_force_range
            parts.append(np.clip(data.cfrc_ext, lo, hi)[1:].ravel())
        return np.concatenate([np.ravel(p) for p in parts])

    def get_obs(self) -> np.ndarray:
        if self._obs is None:
            data, ma = self._data(), self._ma
            obs = np.zeros((self.n_agents, self.obs_shape), dtype=np.float32)
            root = np.concatenate([data.qpos[self._root_qpos], data.qvel[self._root_qvel]]) if self.add_root_obs else None
            for i in range(self.n_agents):
                if ma.agent_obsk is None:
                    o = self._state_of(data)
                else:
                    o = self._build_obs(data, ma.k_dicts[i], ma.local_categories, ma.mujoco_globals,
                                        ma.global_categories)
                if root is not None:
                    o = np.concatenate([o, root])
                obs[i, :len(o)] = o
            obs[:, -1] = self._flag()
            self._obs = obs
        return self._obs.copy()

    def get_state(self) -> np.ndarray:
        if self._state is None:
            self._state = np.append(self._state_of(self._data()), self._flag()).astype(np.float32)
        return self._state.copy()

    @property
    def obs_dims(self) -> list[int]:
        """Each agent's observation size, the flag (the last entry) included: all the same."""
        return [self.obs_shape] * self.n_agents

    # ------------------------------------------------------------------ misc
    def rng_state(self) -> dict:
        """The MuJoCo env's generator and the episode number (which sets the next direction)."""
        return {"np_random": generator_state(self._base.unwrapped.np_random), "episode": self._episode}

    def set_rng_state(self, state: dict) -> None:
        set_generator_state(self._base.unwrapped.np_random, state["np_random"])
        self._episode = int(state["episode"])
