"""Tests for the MaMuJoCo adapter (decomarl.envs.mamujoco)."""
from __future__ import annotations

import glob
import multiprocessing as mp
import os
import tempfile
import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")
pytest.importorskip("mujoco")

import gymnasium  # noqa: E402
from gymnasium_robotics import mamujoco_v1  # noqa: E402
from gymnasium_robotics.envs.multiagent_mujoco import many_segment_swimmer  # noqa: E402

from decomarl.envs.mamujoco import MaMuJoCoEnv  # noqa: E402

warnings.filterwarnings("ignore", category=UserWarning)
ASSETS = os.path.join(os.path.dirname(many_segment_swimmer.__file__), "assets")


def _rand_actions(env: MaMuJoCoEnv, rng: np.random.Generator) -> np.ndarray:
    info = env.get_env_info()
    return rng.uniform(-1, 1, size=(info.n_agents, info.n_actions))


@pytest.mark.parametrize("scenario, conf, n_agents, n_actions, obs_shape, state_shape", [
    ("ManySegmentSwimmer", "2x2", 2, 2, 4, 12),    # 4 hinges: own qpos+qvel; state qpos[2:] (5) + qvel (7)
    ("ManySegmentSwimmer", "10x2", 10, 2, 4, 44),  # 20 hinges: 21 + 23
    ("Ant", "2x4", 2, 4, 61, 105),                 # library obs incl. torso globals; Ant-v5 obs 105
    ("Ant", "4x2", 4, 2, 39, 105),
])
def test_shapes(scenario, conf, n_agents, n_actions, obs_shape, state_shape):
    env = MaMuJoCoEnv(scenario=scenario, agent_conf=conf, agent_obsk=0)
    info = env.get_env_info()
    assert (info.n_agents, info.n_actions, info.obs_shape, info.state_shape) == (
        n_agents, n_actions, obs_shape, state_shape)
    assert info.action_type == "continuous" and not info.discrete
    assert info.episode_limit == 1000
    assert info.action_low == (-1.0,) * n_actions and info.action_high == (1.0,) * n_actions
    obs, state = env.reset(seed=0)
    assert obs.shape == (n_agents, obs_shape) and obs.dtype == np.float32
    assert state.shape == (state_shape,) and state.dtype == np.float32
    assert env.get_avail_actions().shape == (n_agents, n_actions)
    assert np.all(env.get_avail_actions() == 1)
    r, term, trunc, step_info = env.step(_rand_actions(env, np.random.default_rng(0)))
    assert isinstance(r, float) and isinstance(term, bool) and isinstance(trunc, bool)
    assert isinstance(step_info, dict)
    assert env.get_obs().shape == (n_agents, obs_shape)
    assert env.get_state().shape == (state_shape,)
    assert MaMuJoCoEnv.action_type_for({"scenario": scenario}) == "continuous"
    env.close()


def test_uneven_observations_are_zero_padded():
    # obsk=1 on a 3-agent chain: the middle agent sees two neighbours' qpos, the ends one
    env = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="3x2", agent_obsk=1)
    assert env.obs_dims == [5, 6, 5]
    obs, _ = env.reset(seed=1)
    for _ in range(3):
        env.step(_rand_actions(env, np.random.default_rng(1)))
    obs = env.get_obs()
    assert obs.shape == (3, 6)
    assert obs[0, 5] == 0.0 and obs[2, 5] == 0.0 and obs[1, 5] != 0.0
    env.close()


def test_add_root_obs_swimmer():
    base = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="2x2")
    env = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="2x2", add_root_obs=True)
    # Swimmer's root: the root hinge angle qpos[2] and the velocities of slider x, slider y, root hinge
    assert env.get_env_info().obs_shape == base.get_env_info().obs_shape + 4
    env.reset(seed=3)
    base.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(10):
        a = _rand_actions(env, rng)
        env.step(a)
        base.step(a)
    obs, data = env.get_obs(), env._mj.data
    root = np.array([data.qpos[2], data.qvel[0], data.qvel[1], data.qvel[2]], dtype=np.float32)
    assert np.abs(root[1]) > 1e-6  # the swimmer is moving
    for i in range(2):
        np.testing.assert_array_equal(obs[i, :4], base.get_obs()[i])
        np.testing.assert_array_equal(obs[i, 4:], root)
    # what the single-agent observation has beyond the hinges: state = qpos[2:] + qvel
    state = env.get_state()
    np.testing.assert_array_equal(state[[0, 5, 6, 7]], root)


def test_add_root_obs_ant():
    env = MaMuJoCoEnv(scenario="Ant", agent_conf="2x4", add_root_obs=True)
    assert env.get_env_info().obs_shape == 61 + 11  # torso z + quaternion (5), linear + angular velocity (6)
    obs, _ = env.reset(seed=0)
    data = env._mj.data
    np.testing.assert_array_equal(obs[1, 61:], np.concatenate([data.qpos[2:7], data.qvel[:6]]).astype(np.float32))


def test_time_limit_is_truncation():
    env = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="2x2", max_episode_steps=5)
    assert env.get_env_info().episode_limit == 5
    rng = np.random.default_rng(0)
    for _episode in range(2):
        env.reset(seed=0)
        ends = [env.step(_rand_actions(env, rng))[1:3] for _ in range(5)]
        assert ends == [(False, False)] * 4 + [(False, True)]


def test_ant_unhealthy_end_is_termination():
    env = MaMuJoCoEnv(scenario="Ant", agent_conf="2x4")
    env.reset(seed=0)
    qpos, qvel = env._mj.data.qpos.copy(), env._mj.data.qvel.copy()
    qpos[2] = 3.0  # torso above the healthy z range (0.2, 1.0)
    env._mj.set_state(qpos, qvel)
    _, term, trunc, _ = env.step(np.zeros((2, 4)))
    assert term and not trunc


def _generated_swimmer(n_segs: int, seed: int) -> gymnasium.Env:
    fd, path = tempfile.mkstemp(suffix=".xml")
    os.close(fd)
    try:
        many_segment_swimmer.gen_asset(n_segs=n_segs, asset_path=path)
        env = gymnasium.make("Swimmer-v5", xml_file=path)
    finally:
        os.remove(path)
    env.reset(seed=seed)
    return env


def test_reward_equals_single_agent_env():
    env = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="2x2")
    ref = _generated_swimmer(4, seed=7)
    env.reset(seed=7)
    rng = np.random.default_rng(7)
    total = 0.0
    for _ in range(30):
        a = _rand_actions(env, rng)
        r, *_ = env.step(a)
        ref_obs, ref_r, *_ = ref.step(a.reshape(-1))  # 2x2: agent i owns hinges 2i, 2i+1
        assert r == pytest.approx(float(ref_r), abs=1e-12)
        np.testing.assert_allclose(env.get_state(), ref_obs.astype(np.float32))
        total += abs(r)
    assert total > 0


def test_ant_action_order_and_reward():
    env = MaMuJoCoEnv(scenario="Ant", agent_conf="2x4")
    a = np.arange(8, dtype=np.float64).reshape(2, 4)
    # single-agent order [hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3];
    # agent 0 = (hip1, ankle1, hip2, ankle2), agent 1 = (hip3, ankle3, hip4, ankle4)
    np.testing.assert_array_equal(env.global_action(a), [6, 7, 0, 1, 2, 3, 4, 5])
    ref = gymnasium.make("Ant-v5")
    ref.reset(seed=5)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(20):
        a = _rand_actions(env, rng)
        r, term, trunc, _ = env.step(a)
        _, ref_r, ref_term, ref_trunc, _ = ref.step(env.global_action(a))
        assert (r, term, trunc) == (pytest.approx(float(ref_r), abs=1e-12), ref_term, ref_trunc)


@pytest.mark.parametrize("scenario, conf", [("ManySegmentSwimmer", "2x2"), ("Ant", "2x4")])
def test_matches_library_env(scenario, conf):
    """Same obs, state, reward and ends as the env mamujoco_v1 builds by itself."""
    env = MaMuJoCoEnv(scenario=scenario, agent_conf=conf, agent_obsk=0)
    lib = mamujoco_v1.parallel_env(scenario, conf, agent_obsk=0)
    obs, state = env.reset(seed=11)
    lib_obs, _ = lib.reset(seed=11)
    rng = np.random.default_rng(11)
    for t in range(25):
        for i, name in enumerate(lib.possible_agents):
            np.testing.assert_array_equal(obs[i], lib_obs[name].astype(np.float32))
        np.testing.assert_array_equal(state, lib.state().astype(np.float32))
        a = _rand_actions(env, rng)
        r, term, trunc, _ = env.step(a)
        lib_obs, lib_r, lib_term, lib_trunc, _ = lib.step(
            {name: a[i] for i, name in enumerate(lib.possible_agents)})
        name = lib.possible_agents[0]
        assert r == lib_r[name] and term == lib_term[name] and trunc == lib_trunc[name]
        obs, state = env.get_obs(), env.get_state()


def test_list_of_actions_accepted():
    env = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="2x2")
    a = np.array([[0.1, -0.2], [0.3, 0.4]])
    np.testing.assert_array_equal(env.global_action([a[0], a[1]]), a.reshape(-1))
    # extra trailing entries are ignored
    np.testing.assert_array_equal(env.global_action(np.hstack([a, np.ones((2, 3))])), a.reshape(-1))
    with pytest.raises(ValueError, match="actions"):
        env.global_action(np.zeros((3, 2)))


def test_unknown_env_arg_raises():
    with pytest.raises(ValueError, match="bogus_key"):
        MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="2x2", bogus_key=1)
    with pytest.raises(ValueError, match="bogus_key"):
        MaMuJoCoEnv.from_args({"scenario": "ManySegmentSwimmer", "bogus_key": 1})
    with pytest.raises(ValueError, match="scenario"):
        MaMuJoCoEnv(scenario="NoSuchRobot", agent_conf="2x2")


def test_registered():
    from decomarl.registry import envs
    assert envs.get("mamujoco") is MaMuJoCoEnv


def test_xml_is_private_and_removed(monkeypatch):
    paths = []
    real = many_segment_swimmer.gen_asset

    def spy(n_segs, asset_path):
        paths.append(asset_path)
        real(n_segs=n_segs, asset_path=asset_path)

    monkeypatch.setattr(many_segment_swimmer, "gen_asset", spy)
    env = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="10x2")
    assert len(paths) == 1
    assert not os.path.abspath(paths[0]).startswith(os.path.abspath(ASSETS))
    assert not os.path.exists(paths[0])
    env.reset(seed=0)
    env.step(np.zeros((10, 2)))


def _worker(barrier, queue, rounds: int) -> None:
    for _ in range(rounds):
        try:
            barrier.wait(timeout=60)
            env = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="10x2")
            obs, _ = env.reset(seed=os.getpid())
            for _ in range(3):
                env.step(np.random.uniform(-1, 1, (10, 2)))
            queue.put(("ok", env.get_obs().shape))
            env.close()
        except Exception as e:  # report, don't hang the parent
            queue.put(("error", repr(e)))


def test_parallel_creation():
    """Four processes build the 10x2 swimmer at the same moment, three times over."""
    n_proc, rounds = 4, 3
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    barrier, queue = ctx.Barrier(n_proc), ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(barrier, queue, rounds)) for _ in range(n_proc)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=120) for _ in range(n_proc * rounds)]
    for p in procs:
        p.join(timeout=60)
    assert results == [("ok", (10, 4))] * (n_proc * rounds), results
    assert not glob.glob(os.path.join(ASSETS, "*.auto.xml"))


def test_render():
    env = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="2x2")
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as e:  # no usable OpenGL (EGL / OSMesa) on this machine
        pytest.skip(f"no headless OpenGL backend for MuJoCo rendering: {e!r}")
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 0
    env.close()


def test_rng_state_round_trip_gives_the_same_next_episode():
    """A checkpoint's env generator state (plain data) brings back the next reset's start noise."""
    import json

    from decomarl.envs.mamujoco import MaMuJoCoEnv
    env = MaMuJoCoEnv("ManySegmentSwimmer", "2x2", 0)
    try:
        env.reset(seed=3)
        saved = json.loads(json.dumps(env.rng_state()))
        want = env.reset()[1]
        other = env.reset()[1]
        env.set_rng_state(saved)
        got = env.reset()[1]
        assert np.array_equal(got, want) and not np.array_equal(other, want)
    finally:
        env.close()
