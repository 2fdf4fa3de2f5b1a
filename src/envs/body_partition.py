"""Agents from a MuJoCo robot's body: the ``auto`` partition and observation slices of ``gym_split``.

``limb_partition(model)`` reads the loaded ``mujoco.MjModel``: each actuator drives a joint
(``actuator_trnid``), each joint sits on a body (``jnt_bodyid``), each body has a parent
(``body_parentid``). The *root body* is the world's child whose subtree holds every actuated
body (the torso with the free or planar root joints; a fixed-base arm's first link); when the
actuated bodies hang under several of the world's children, the world itself is the root. Each
subtree hanging off the root is one limb and one agent, holding every actuator in it. Actuators
on the root body itself (a fixed arm's shoulder) are an agent of their own, listed first: merging
them into the "nearest" limb would pick one of several limbs that are equally near.
Limbs come in body order, each agent's actuators in the env's action order.

``joint_obs_slices(env, partition)`` gives each agent the observation indices of its own joints'
positions and velocities followed by the root body's (MaMuJoCo's local observations with the
root appended). It needs the env's observation layout, known for the Gymnasium MuJoCo v5 robots
whose observation starts with ``qpos[skip:]`` then ``qvel`` (``skip`` = the x, or x and y,
positions left out when ``exclude_current_positions_from_observation`` is on); for any other
env it refuses rather than guess.
"""
from __future__ import annotations

import importlib
from typing import Any, Sequence

import numpy as np

# Gymnasium MuJoCo v5 env classes whose observation begins with qpos[skip:], qvel (their
# _get_obs): skip = positions left out with exclude_current_positions_from_observation
OBS_LAYOUTS = {
    ("gymnasium.envs.mujoco.half_cheetah_v5", "HalfCheetahEnv"): 1,
    ("gymnasium.envs.mujoco.hopper_v5", "HopperEnv"): 1,  # qvel clipped to [-10, 10]
    ("gymnasium.envs.mujoco.walker2d_v5", "Walker2dEnv"): 1,  # qvel clipped to [-10, 10]
    ("gymnasium.envs.mujoco.swimmer_v5", "SwimmerEnv"): 2,
    ("gymnasium.envs.mujoco.ant_v5", "AntEnv"): 2,
    ("gymnasium.envs.mujoco.humanoid_v5", "HumanoidEnv"): 2,
    ("gymnasium.envs.mujoco.humanoidstandup_v5", "HumanoidStandupEnv"): 2,
}


def mujoco_model(env: Any) -> Any | None:
    """The ``mujoco.MjModel`` of a Gymnasium MuJoCo env (through its wrappers), else None."""
    model = getattr(getattr(env, "unwrapped", env), "model", None)
    try:
        import mujoco
    except ImportError:
        return None
    return model if isinstance(model, mujoco.MjModel) else None


def _name(model: Any, kind: Any, i: int, fallback: str) -> str:
    import mujoco

    return mujoco.mj_id2name(model, kind, i) or fallback


def actuator_joints(model: Any, key: str = "env_args.partition") -> np.ndarray:
    """The joint each actuator drives; a one-line error naming ``key`` for one that drives a
    tendon, site or body instead (no joint tells where it sits)."""
    import mujoco

    for a in range(model.nu):
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            name = _name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a, f"#{a}")
            raise ValueError(f"{key}: auto: actuator {name} drives no joint (transmission "
                             f"{mujoco.mjtTrn(model.actuator_trntype[a]).name}); give the partition as lists")
    return np.asarray(model.actuator_trnid[:, 0], dtype=np.int64)


def root_body(model: Any) -> int:
    """The world's child holding every actuated body, or 0 (the world) if there are several."""
    parent = model.body_parentid
    tops = set()
    for j in actuator_joints(model):
        b = int(model.jnt_bodyid[j])
        while parent[b] != 0:
            b = int(parent[b])
        tops.add(b)
    return tops.pop() if len(tops) == 1 else 0


def limb_partition(model: Any) -> tuple[list[list[int]], list[str]]:
    """(action indices per agent, each agent's name): the root body's own actuators (if any),
    then one agent per subtree hanging off the root body that holds an actuator."""
    import mujoco

    root, parent = root_body(model), model.body_parentid
    groups: dict[int, list[int]] = {}
    for a, j in enumerate(actuator_joints(model)):
        b = int(model.jnt_bodyid[j])
        while b != root and parent[b] != root:
            b = int(parent[b])
        groups.setdefault(b, []).append(a)
    order = sorted(groups, key=lambda b: (b != root, b))
    names = [_name(model, mujoco.mjtObj.mjOBJ_BODY, b, f"body{b}") for b in order]
    return [groups[b] for b in order], names


def _joint_ranges(model: Any, j: int) -> tuple[range, range]:
    """qpos and qvel indices of joint ``j``."""
    import mujoco

    nq, nv = {mujoco.mjtJoint.mjJNT_FREE: (7, 6), mujoco.mjtJoint.mjJNT_BALL: (4, 3)}.get(
        mujoco.mjtJoint(model.jnt_type[j]), (1, 1))
    q, v = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
    return range(q, q + nq), range(v, v + nv)


def observed_position_skip(env: Any, key: str = "env_args.obs_slices") -> int:
    """How many leading qpos entries the env's observation leaves out; a one-line error naming
    ``key`` for an env whose observation layout is not known here."""
    base = getattr(env, "unwrapped", env)
    for (module, cls), skip in OBS_LAYOUTS.items():
        try:
            known = getattr(importlib.import_module(module), cls)
        except (ImportError, AttributeError):
            continue
        if isinstance(base, known):
            return skip if getattr(base, "_exclude_current_positions_from_observation", False) else 0
    supported = ", ".join(c.removesuffix("Env") for _, c in OBS_LAYOUTS)
    raise ValueError(f"{key}: auto: the observation layout of {type(base).__name__} is not known "
                     f"(known: {supported}); give the slices as lists")


def joint_obs_slices(env: Any, partition: Sequence[Sequence[int]], key: str = "env_args.obs_slices") -> list[list[int]]:
    """Per agent: the observation indices of its joints' qpos, its joints' qvel, then the root
    body's joints' qpos and qvel (positions the observation leaves out are left out here too)."""
    model = mujoco_model(env)
    if model is None:
        raise ValueError(f"{key}: auto needs a MuJoCo env; give the slices as lists")
    skip = observed_position_skip(env, key)
    qvel_at = model.nq - skip  # the observation's index of qvel[0]
    joints = actuator_joints(model, key)
    root = root_body(model)
    root_joints = [j for j in range(model.njnt) if model.jnt_bodyid[j] == root] if root else []

    def indices(js: Sequence[int]) -> list[int]:
        pos = [i - skip for j in js for i in _joint_ranges(model, j)[0] if i >= skip]
        vel = [qvel_at + i for j in js for i in _joint_ranges(model, j)[1]]
        return pos + vel

    out = []
    for group in partition:
        own = sorted({int(joints[a]) for a in group} - set(root_joints))
        out.append(indices(own) + indices(root_joints))
    return out
