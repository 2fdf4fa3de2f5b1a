"""The Ant direction experiment (decomarl.envs.ant_direction; SPEC §2.3, thesis §7.5), on the real
MuJoCo Ant: the flag, the alternation, the half-turn mirror, the reward, the action orders, exact
resumes, bad env_args and a short JAD3 run evaluated with and without the rotation."""
from __future__ import annotations

import json
import math
import os
import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")
pytest.importorskip("mujoco")

from decomarl.envs.ant_direction import LEFT, RIGHT, AntDirectionEnv  # noqa: E402
from decomarl.envs.mamujoco import MaMuJoCoEnv  # noqa: E402
from decomarl.runners.make_env import make_env  # noqa: E402

from conftest import make_cfg, read_metrics, read_run, run_main, sacred_run_dirs  # noqa: E402

warnings.filterwarnings("ignore", category=UserWarning)
# the thesis's observations: own hinges' qpos/qvel and the torso's velocities
THESIS_OBS = {"local_categories": [["qpos", "qvel"]], "global_categories": ["qvel"]}
SPEC_ORDER = ["hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"]


def _joint(env: AntDirectionEnv, name: str) -> tuple[int, int]:
    """(qpos address, qvel address) of a named joint."""
    j = env._mj.model.joint(name)
    return int(j.qposadr[0]), int(j.dofadr[0])


def _actuated_joint(model, k: int) -> str:
    return model.joint(int(model.actuator_trnid[k, 0])).name


def test_flag_alternates_by_episode_and_is_last_in_obs_and_state():
    env = AntDirectionEnv(**THESIS_OBS)
    plain = MaMuJoCoEnv(scenario="Ant", agent_conf="2x4", agent_obsk=0, **THESIS_OBS)
    info, plain_info = env.get_env_info(), plain.get_env_info()
    assert (info.obs_shape, info.state_shape) == (plain_info.obs_shape + 1, plain_info.state_shape + 1) == (15, 106)
    flags = []
    for _ in range(4):
        obs, state = env.reset()
        assert np.all(obs[:, -1] == state[-1])
        flags.append(float(state[-1]))
    assert flags == [RIGHT, LEFT, RIGHT, LEFT]
    # a seeded reset numbers its episode with the seed: the test seeds get the same direction every time
    assert env.reset(seed=1_000_001)[1][-1] == LEFT and env.reset()[1][-1] == RIGHT
    obs, state = env.reset(seed=1_000_000)
    assert state[-1] == RIGHT and not env.left
    # a right episode is the MaMuJoCo Ant itself, plus the flag
    p_obs, p_state = plain.reset(seed=1_000_000)
    np.testing.assert_array_equal(obs[:, :-1], p_obs)
    np.testing.assert_array_equal(state[:-1], p_state)
    a = np.random.default_rng(0).uniform(-1, 1, (2, 4))
    assert env.step(a)[0] == plain.step(a)[0]
    np.testing.assert_array_equal(env.get_obs()[:, :-1], plain.get_obs())
    np.testing.assert_array_equal(env.get_state()[:-1], plain.get_state())
    for direction, flag in (("right", RIGHT), ("left", LEFT)):
        fixed = AntDirectionEnv(direction=direction, **THESIS_OBS)
        assert {float(fixed.reset()[1][-1]) for _ in range(3)} == {flag}
        fixed.close()
    env.close()
    plain.close()


def test_thesis_numbering_counts_resets_and_goes_left_first():
    """episode_numbering: count, first_direction: left (the thesis's env): every env's resets
    count from 0 whatever the seed, and even-numbered episodes go left."""
    env = AntDirectionEnv(episode_numbering="count", first_direction="left", **THESIS_OBS)
    flags = [float(env.reset(seed=s)[1][-1]) for s in (7, None, 1_000_001, None, 8)]
    assert flags == [LEFT, RIGHT, LEFT, RIGHT, LEFT]
    env.close()
    seeded = AntDirectionEnv(first_direction="left", **THESIS_OBS)  # numbered by the seed, left first
    assert [float(seeded.reset(seed=s)[1][-1]) for s in (7, None, 8)] == [RIGHT, LEFT, LEFT]
    seeded.close()


def _mirrored_pair(mirror: str, env_args: dict) -> tuple[AntDirectionEnv, AntDirectionEnv, np.random.Generator]:
    """A left episode with the rotation in a random mid-walk state, and one without it whose
    physical robot is that state turned by 180° (what the rotated episode shows its agents)."""
    turned = AntDirectionEnv(direction="left", rotate=True, mirror=mirror, **env_args)
    plain = AntDirectionEnv(direction="left", rotate=False, mirror=mirror, **env_args)
    rng = np.random.default_rng(3)
    turned.reset(seed=5)
    plain.reset(seed=6)
    n = turned.get_env_info().n_agents, turned.get_env_info().n_actions
    for _ in range(25):
        turned.step(rng.uniform(-1, 1, n))
    m, src, dst = turned._mirror, turned._mj.data, plain._mj.data
    seen = m.data(src)
    plain._mj.set_state(seen.qpos, seen.qvel)
    dst.qacc_warmstart[:] = m.v_sign * src.qacc_warmstart[m.v_index]  # the solver's start, turned too
    plain._view = plain._obs = plain._state = None
    return turned, plain, rng


@pytest.mark.parametrize("env_args", [THESIS_OBS, {"agent_conf": "4x2", "agent_obsk": 1, "add_root_obs": True}],
                         ids=["2x4-thesis-obs", "4x2-obsk1-contact-forces"])
def test_rotated_left_step_is_the_mirror_image_of_a_plain_left_step(env_args):
    # the rotated episode's agents see exactly what agents see without the rotation when the robot
    # is the turned one, and the same actions keep it so: the half turn is a symmetry of the Ant
    turned, plain, rng = _mirrored_pair("exact", env_args)
    n = turned.get_env_info().n_agents, turned.get_env_info().n_actions
    np.testing.assert_allclose(turned.get_obs(), plain.get_obs(), atol=1e-6)
    for t in range(40):
        a = rng.uniform(-1, 1, n)
        (r1, te1, tr1, _), (r2, te2, tr2, _) = turned.step(a), plain.step(a)
        np.testing.assert_allclose(turned.get_obs(), plain.get_obs(), atol=1e-4, err_msg=f"step {t}")
        np.testing.assert_allclose(turned.get_state(), plain.get_state(), atol=1e-4, err_msg=f"step {t}")
        assert r1 == pytest.approx(r2, abs=1e-3) and (te1, tr1) == (te2, tr2)
    assert np.abs(plain.get_state()[:-1]).max() > 0.1  # a real walk, not a resting robot
    turned.close()
    plain.close()


def test_thesis_relabelling_without_hinge_signs_is_not_a_symmetry():
    # the same pairing with the thesis's relabelling: the agents' view drifts from the physics at once
    turned, plain, rng = _mirrored_pair("thesis", THESIS_OBS)
    gap = 0.0
    for _ in range(5):
        a = rng.uniform(-1, 1, (2, 4))
        turned.step(a)
        plain.step(a)
        gap = max(gap, float(np.abs(turned.get_obs() - plain.get_obs()).max()))
    assert gap > 0.5
    turned.close()
    plain.close()


@pytest.mark.parametrize("mirror", ["exact", "thesis"])
def test_left_episodes_swap_the_legs_as_the_thesis_describes(mirror):
    # 2x4: agent 0 drives legs 1, 2 and agent 1 legs 3, 4; turned, agent 0 gets legs 3, 4 and
    # agent 1 legs 1, 2 (thesis Fig. 51); the torso's x/y linear and angular velocities reverse
    env = AntDirectionEnv(direction="left", mirror=mirror, **THESIS_OBS)
    model, data = env._mj.model, env._mj.data
    ankle = -1.0 if mirror == "exact" else 1.0  # the exact half turn flips the ankles' axes
    obs, state = env.reset(seed=1)
    for _ in range(10):
        env.step(np.random.default_rng(1).uniform(-1, 1, (2, 4)))
    obs, state = env.get_obs(), env.get_state()
    # agent 0's observation: (ankle1, ankle2, hip1, hip2) x (qpos, qvel) of the turned robot
    expect = []
    for name, sign in (("ankle_3", ankle), ("ankle_4", ankle), ("hip_3", 1.0), ("hip_4", 1.0)):
        q, v = _joint(env, name)
        expect += [sign * data.qpos[q], sign * data.qvel[v]]
    torso_v = data.qvel[:6] * np.array([-1, -1, 1, -1, -1, 1])
    np.testing.assert_allclose(obs[0], np.r_[expect, torso_v, LEFT], rtol=1e-5, atol=1e-6)
    w, x, y, z = data.qpos[3:7]
    quat = [w, -x, -y, z] if mirror == "exact" else [-z, y, -x, w]
    np.testing.assert_allclose(state[1:5], quat, rtol=1e-5, atol=1e-6)
    # agent 0's four action slots drive hip_3, ankle_3, hip_4, ankle_4; agent 1's hip_1 .. ankle_2
    for agent, joints in ((0, ["hip_3", "ankle_3", "hip_4", "ankle_4"]), (1, ["hip_1", "ankle_1", "hip_2", "ankle_2"])):
        for slot, name in enumerate(joints):
            a = np.zeros((2, 4))
            a[agent, slot] = 0.5
            env.step(a)
            (k,) = np.flatnonzero(data.ctrl)
            assert _actuated_joint(model, k) == name
            assert data.ctrl[k] == (0.5 * ankle if name.startswith("ankle") else 0.5)
    env.close()


def test_reward_follows_the_flagged_direction():
    rng = np.random.default_rng(2)
    actions = rng.uniform(-1, 1, (30, 2, 4))
    envs = {d: AntDirectionEnv(direction=d, rotate=False, **THESIS_OBS) for d in ("right", "left")}
    turned = AntDirectionEnv(direction="left", rotate=True, **THESIS_OBS)
    for e in (*envs.values(), turned):
        e.reset(seed=0)
    forward = 0.0
    for a in actions:
        # without the rotation both robots move alike: the forward term counts +x right, -x left
        (r_right, *_, info), (r_left, *_) = envs["right"].step(a), envs["left"].step(a)
        assert r_left == pytest.approx(r_right - 2 * info["reward_forward"], abs=1e-9)
        forward += info["reward_forward"]
        # with the rotation the physical robot earns the Ant's own reward (walking right)
        r_turned, *_, t_info = turned.step(a)
        own = t_info["reward_forward"] + t_info["reward_survive"] + t_info["reward_ctrl"] + t_info["reward_contact"]
        assert r_turned == pytest.approx(own, abs=1e-9)
    assert abs(forward) > 0.05  # the robots did move along x
    for e in (*envs.values(), turned):
        e.close()


def test_left_reward_whole_negates_the_whole_reward_without_the_rotation():
    """left_reward: whole (the thesis's test episodes): a left episode without the rotation
    earns minus the Ant's whole reward (alive bonus and costs too); a right one is unchanged."""
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, (20, 2, 4))
    right = AntDirectionEnv(direction="right", rotate=False, left_reward="whole", **THESIS_OBS)
    left = AntDirectionEnv(direction="left", rotate=False, left_reward="whole", **THESIS_OBS)
    for e in (right, left):
        e.reset(seed=0)
    for a in actions:
        (r_right, *_, info), (r_left, *_) = right.step(a), left.step(a)
        own = info["reward_forward"] + info["reward_survive"] + info["reward_ctrl"] + info["reward_contact"]
        assert r_right == pytest.approx(own, abs=1e-9) and r_left == pytest.approx(-own, abs=1e-9)
    assert abs(own) > 0.1
    for e in (right, left):
        e.close()


def test_test_env_args_apply_to_the_test_env_only():
    """``test_env_args`` overrides env_args for the test envs (both runners build them so)."""
    from decomarl.registry import runners
    from conftest import make_cfg
    cfg = make_cfg("jad3", "ant_direction", {"test_env_args": {"rotate": False, "left_reward": "whole"},
                                              "test_nepisode": 2, "batch_size_run": 1, "compile": False})
    r = runners.get(cfg.runner)(cfg)
    try:
        train_env, test_env = r.vec.envs[0], r.test_vec.envs[0]
        assert (train_env.rotate, train_env.left_reward) == (True, "forward")
        assert (test_env.rotate, test_env.left_reward) == (False, "whole")
    finally:
        r.close()


def test_rotation_off_changes_what_the_agents_see_on_left_episodes_only():
    on, off = (AntDirectionEnv(rotate=r, **THESIS_OBS) for r in (True, False))
    a = np.random.default_rng(4).uniform(-1, 1, (2, 4))
    for seed, left in ((10, False), (11, True)):
        (_, s1), (_, s2) = on.reset(seed=seed), off.reset(seed=seed)
        on.step(a)
        off.step(a)
        assert on.left == off.left == left and on.turned == left and not off.turned
        differ = not np.allclose(on.get_obs(), off.get_obs())
        assert differ == left and (not np.allclose(s1, s2)) == left
    on.close()
    off.close()


def test_single_agent_action_order_is_the_actuator_order():
    env = AntDirectionEnv(**THESIS_OBS)
    model = env._mj.model
    assert [_actuated_joint(model, k) for k in range(model.nu)] == SPEC_ORDER
    for k in range(model.nu):
        u = np.zeros(model.nu)
        u[k] = 1.0
        per_agent = env.split_single_action(u)
        np.testing.assert_array_equal(env.global_action(per_agent), u)
        agent, slot = np.argwhere(per_agent == 1.0)[0]
        # 2x4 in MaMuJoCo: agent 0 = (hip_1, ankle_1, hip_2, ankle_2), agent 1 = (hip_3, ankle_3, hip_4, ankle_4)
        assert SPEC_ORDER[k] == ["hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3", "hip_4", "ankle_4"][4 * agent + slot]
    env.close()


def test_single_agent_view_steps_mujoco_in_the_actuator_order():
    cfg = make_cfg("td3", "ant_direction", {"env_args.direction": "right"})
    view = make_env(cfg)
    model, data = view.env._mj.model, view.env._mj.data
    assert view.get_env_info().n_actions == model.nu == 8
    view.reset(seed=0)
    for k, name in enumerate(SPEC_ORDER):
        u = np.zeros(8)
        u[k] = 0.7
        view.step(u)
        (hit,) = np.flatnonzero(data.ctrl)
        assert _actuated_joint(model, hit) == name and data.ctrl[hit] == pytest.approx(0.7)
    view.close()


def test_rng_state_resumes_the_directions_and_the_reset_noise():
    a, b = AntDirectionEnv(**THESIS_OBS), AntDirectionEnv(**THESIS_OBS)
    a.reset(seed=3)
    a.reset()
    saved = json.loads(json.dumps(a.rng_state()))  # plain data, as checkpoints hold it
    expect = [a.reset() for _ in range(3)]
    b.reset(seed=99)
    b.set_rng_state(saved)
    for (o1, s1), (o2, s2) in zip(expect, (b.reset() for _ in range(3))):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(s1, s2)
    assert [s[-1] for _, s in expect] == [LEFT, RIGHT, LEFT]  # episodes 5, 6, 7
    a.close()
    b.close()


@pytest.mark.parametrize("kwargs, needle", [
    ({"direction": "up"}, "env_args.direction"),
    ({"mirror": "flip"}, "env_args.mirror"),
    ({"rotate": "false"}, "env_args.rotate"),
    ({"left_reward": "all"}, "env_args.left_reward"),
    ({"episode_numbering": "random"}, "env_args.episode_numbering"),
    ({"first_direction": "up"}, "env_args.first_direction"),
    ({"agent_conf": "8x1"}, "env_args.agent_conf"),
    ({"local_categories": [["qpos", "cinert"]]}, "env_args.local_categories"),
    ({"global_categories": ["cfrc_ext"]}, "env_args.global_categories"),
    ({"scenario": "Ant"}, "env_args.scenario"),
])
def test_bad_env_args_are_one_line_errors(kwargs, needle):
    with pytest.raises(ValueError) as e:
        AntDirectionEnv.from_args({**THESIS_OBS, **kwargs})
    msg = str(e.value)
    assert msg.startswith(needle) and "\n" not in msg


@pytest.mark.parametrize("update, needle", [
    ("env_args.direction=up", "env_args.direction"),  # the YAML spec's choices
    ("env_args.local_categories=[['cinert']]", "env_args.local_categories"),  # the adapter's check
])
def test_bad_env_args_exit_2_from_main(update, needle, tmp_path):
    proc = run_main(["--config=jad3", "--env-config=ant_direction", "with", f"local_results_path={tmp_path / 'res'}",
                     update], cwd=str(tmp_path))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith(f"decomarl: error: {needle}"), proc.stderr
    assert not (tmp_path / "res").exists()


@pytest.mark.slow
def test_jad3_trains_and_evaluates_with_and_without_the_rotation(tmp_path):
    res = tmp_path / "res"
    common = ["env_args.max_episode_steps=100", "test_nepisode=2", "use_tensorboard=False", "use_tqdm=False",
              f"local_results_path={res}"]
    proc = run_main(["--config=jad3", "--env-config=ant_direction", "with", "t_max=400", "start_steps=150",
                     "learning_starts=150", "batch_size=32", "test_interval=200", "log_interval=200",
                     "save_model_interval=200", "compile=False", "save_buffer=False", *common], cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-3000:]
    (run_dir,) = sacred_run_dirs(str(res))
    metrics = read_metrics(run_dir)
    for key in ("critic_loss", "actor_loss", "test_return_mean", "return_mean"):
        assert metrics[key]["values"] and all(math.isfinite(v) for v in metrics[key]["values"]), key
    assert max(metrics["critic_loss"]["steps"]) >= 200  # learner updates happened after the start steps
    trained = read_run(run_dir)["result"]["test_return_mean"]
    # the final checkpoint evaluated on the same two test episodes (right, left), rotation off
    proc = run_main(["--config=jad3", "--env-config=ant_direction", "with", "evaluate=True",
                     f"checkpoint_path={run_dir}", "env_args.rotate=False", *common], cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-3000:]
    (evaluated,) = [d for d in sacred_run_dirs(str(res)) if d != run_dir]
    plain = read_run(evaluated)["result"]["test_return_mean"]
    with open(os.path.join(evaluated, "config.json")) as f:
        assert json.load(f)["env_args"]["rotate"] is False
    assert math.isfinite(plain) and plain != pytest.approx(trained, abs=1e-6)
