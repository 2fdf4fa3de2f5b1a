"""gym_split's named partitions: ``auto`` (agents from the MuJoCo robot's kinematic tree), ``<k>``
contiguous agents, ``per_dim``; ``obs_slices=auto`` against the raw qpos/qvel of the model."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from conftest import run_main
from decomarl.envs.gym_split import GymSplitEnv


def actuator_names(env: GymSplitEnv) -> list[list[str]]:
    """Each agent's actuators, named by the joint they drive."""
    model = env._env.unwrapped.model
    return [[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[a, 0]) for a in g]
            for g in env.partition]


AUTO = {
    "HalfCheetah-v5": [["bthigh", "bshin", "bfoot"], ["fthigh", "fshin", "ffoot"]],
    "Walker2d-v5": [["thigh_joint", "leg_joint", "foot_joint"],
                    ["thigh_left_joint", "leg_left_joint", "foot_left_joint"]],
    # body order: front left, front right, back, right back (the env's action order starts at hip_4)
    "Ant-v5": [["hip_1", "ankle_1"], ["hip_2", "ankle_2"], ["hip_3", "ankle_3"], ["hip_4", "ankle_4"]],
    # the abdomen's subtree carries the pelvis and both legs; the arms hang off the torso
    "Humanoid-v5": [["abdomen_y", "abdomen_z", "abdomen_x", "right_hip_x", "right_hip_z", "right_hip_y",
                     "right_knee", "left_hip_x", "left_hip_z", "left_hip_y", "left_knee"],
                    ["right_shoulder1", "right_shoulder2", "right_elbow"],
                    ["left_shoulder1", "left_shoulder2", "left_elbow"]],
    # a fixed-base arm: the first link (the root) has its own actuator, the rest is one limb
    "Pusher-v5": [["r_shoulder_pan_joint"],
                  ["r_shoulder_lift_joint", "r_upper_arm_roll_joint", "r_elbow_flex_joint",
                   "r_forearm_roll_joint", "r_wrist_flex_joint", "r_wrist_roll_joint"]],
    "Hopper-v5": [["thigh_joint", "leg_joint", "foot_joint"]],  # one leg: one agent
}


@pytest.mark.parametrize("env_id", list(AUTO))
def test_auto_gives_one_agent_per_limb(env_id):
    env = GymSplitEnv.from_args({"id": env_id, "partition": "auto"})
    n_dims = env._env.action_space.shape[0]
    flat = sorted(a for g in env.partition for a in g)
    assert flat == list(range(n_dims)), "every actuator in exactly one agent"
    assert actuator_names(env) == AUTO[env_id]
    assert env.get_env_info().n_agents == len(AUTO[env_id])
    # the agents act on their own limb: a unit action of agent 0 moves only agent 0's dims
    a = np.zeros((env.n_agents, env.n_actions))
    a[0, :len(env.partition[0])] = 1.0
    assert np.flatnonzero(env.global_action(a)).tolist() == sorted(env.partition[0])
    env.close()


@pytest.mark.parametrize("k, want", [(1, [[0, 1, 2, 3, 4, 5]]), (2, [[0, 1, 2], [3, 4, 5]]),
                                     (4, [[0, 1], [2, 3], [4], [5]]), ("3", [[0, 1], [2, 3], [4, 5]]),
                                     (6, [[0], [1], [2], [3], [4], [5]])])
def test_k_agents_of_contiguous_dims(k, want):
    env = GymSplitEnv.from_args({"id": "HalfCheetah-v5", "partition": k})
    assert env.partition == want
    assert env.action_dims == [len(g) for g in want]
    env.close()


def test_per_dim_by_name_is_the_default():
    named = GymSplitEnv.from_args({"id": "Hopper-v5", "partition": "per_dim"})
    default = GymSplitEnv.from_args({"id": "Hopper-v5"})
    assert named.partition == default.partition == [[0], [1], [2]]


@pytest.mark.parametrize("args, needle", [
    ({"id": "Pendulum-v1", "partition": "auto"}, "env_args.partition: auto needs a MuJoCo env and Pendulum-v1"),
    ({"id": "Pendulum-v1", "obs_slices": "auto"}, "env_args.obs_slices: auto needs a MuJoCo env"),
    ({"id": "Pusher-v5", "partition": "auto", "obs_slices": "auto"},
     "env_args.obs_slices: auto: the observation layout of PusherEnv is not known"),
    ({"id": "HalfCheetah-v5", "partition": 7}, "env_args.partition: 7 agents for 6 action dims"),
    ({"id": "HalfCheetah-v5", "partition": 0}, "env_args.partition: 0 agents"),
    ({"id": "HalfCheetah-v5", "partition": "limbs"}, "env_args.partition: unknown name 'limbs'"),
])
def test_bad_named_partitions_are_one_line_errors(args, needle):
    with pytest.raises(ValueError) as e:
        GymSplitEnv.from_args(args)
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_auto_on_a_non_mujoco_env_ends_main_with_one_line(tmp_path):
    r = run_main(["--config=jad3", "--env-config=gym_split", "with", "env_args.id=Pendulum-v1",
                  "env_args.partition=auto"], cwd=str(tmp_path))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
    assert lines[0].startswith("decomarl: error: env_args.partition: auto needs a MuJoCo env"), lines[0]
    assert not (tmp_path / "results").exists()


def joint_values(data, names: list[str], skip_root_xy: int, root: str | None, clip: float | None) -> np.ndarray:
    """Own joints' qpos, own joints' qvel, then the root joint(s)' qpos (without the x / x, y
    the observation leaves out) and qvel, read by name from MjData."""
    vel = (lambda v: np.clip(v, -clip, clip)) if clip else (lambda v: v)
    own_q = [data.joint(n).qpos for n in names]
    own_v = [vel(data.joint(n).qvel) for n in names]
    roots = root.split(",") if root else []
    root_q = np.concatenate([data.joint(n).qpos for n in roots])[skip_root_xy:] if roots else np.zeros(0)
    root_v = [vel(data.joint(n).qvel) for n in roots]
    return np.concatenate([*own_q, *own_v, root_q, *root_v])


@pytest.mark.parametrize("env_id, root, skip, clip", [
    ("HalfCheetah-v5", "rootx,rootz,rooty", 1, None),
    ("Walker2d-v5", "rootx,rootz,rooty", 1, 10.0),
    ("Ant-v5", "root", 2, None),
    ("Humanoid-v5", "root", 2, None),
])
def test_obs_slices_auto_are_own_joints_then_the_root(env_id, root, skip, clip):
    env = GymSplitEnv.from_args({"id": env_id, "partition": "auto", "obs_slices": "auto"})
    data, model = env._env.unwrapped.data, env._env.unwrapped.model
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, (env.n_agents, env.n_actions)))
        obs = env.get_obs()
        for i, names in enumerate(actuator_names(env)):
            joints = sorted(set(names), key=lambda n: model.joint(n).id)  # in the model's joint order
            want = joint_values(data, joints, skip, root, clip).astype(np.float32)
            assert len(env.obs_slices[i]) == len(want)
            np.testing.assert_array_equal(obs[i, :len(want)], want)
            assert np.all(obs[i, len(want):] == 0)
    assert env.get_env_info().obs_shape == max(len(s) for s in env.obs_slices)
    env.close()


def test_relation_of_two_partitions():
    from decomarl.studies.partition_table import relation
    auto = [[2, 3], [4, 5], [6, 7], [0, 1]]
    assert relation([[3, 2], [5, 4], [7, 6], [1, 0]], auto) == "same"
    assert relation([[2, 3, 4, 5], [6, 7, 0, 1]], auto) == "coarser"
    assert relation([[j] for j in range(8)], auto) == "finer"
    assert relation([[2, 4], [3, 5], [6, 7], [0, 1]], auto) == "different"


def test_docs_partition_table_is_current():
    """docs/partitions.md is what ``python -m decomarl partition_table`` writes now."""
    import os

    from conftest import ROOT
    from decomarl.studies.partition_table import ROBOTS, build
    with open(os.path.join(ROOT, "docs", "partitions.md")) as f:
        assert f.read() == build(ROBOTS), "regenerate: python -m decomarl partition_table --out docs/partitions.md"
