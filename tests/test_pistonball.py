"""The Pistonball adapter: flag observations from hand-placed physics, rewards against the raw
env, terminated vs truncated, action maps, render, env_args checks.

Geometry (PettingZoo pistonball_v6, pymunk y grows downward): wall 40 px, piston i spans
x in [40 + 40 i, 80 + 40 i] and its body sits at x = 45 + 40 i; the ball's radius is 40; a
piston's top is its body y - 5; the lowest piston y is 491, the highest 427.
"""
from __future__ import annotations

import numpy as np
import pytest

from decomarl.envs.pistonball import PistonballEnv, ball_over_pistons, flag_observations

PISTON_LOW_Y = 491  # lowest piston position (560 - 40 - (40 - 11))
PISTON_HIGH_Y = PISTON_LOW_Y - 64


def piston_left(n: int) -> np.ndarray:
    return 40.0 + 40.0 * np.arange(n)


def expected_flags(n: int, ball_x: float, ball_y: float, piston_y: np.ndarray, reference: str = "body") -> np.ndarray:
    """The thesis's flags, written out the slow way (flag 4 against the piston body's position,
    or with ``reference="top"`` against its top edge, 5 px higher)."""
    flags = np.zeros((n, 4), np.float32)
    lo, hi = ball_x - 40, ball_x + 40
    over = [lo < 80 + 40 * i and hi > 40 + 40 * i for i in range(n)]
    for i in range(n):
        left = i > 0 and over[i - 1]
        right = i < n - 1 and over[i + 1]
        above = ball_y + 40 < piston_y[i] - (5 if reference == "top" else 0)
        flags[i] = [over[i], left, right, (over[i] or left or right) and above]
    return flags


@pytest.fixture
def env5():
    env = PistonballEnv(n_pistons=5, time_penalty=-0.25, max_cycles=125)
    env.reset(seed=0)
    yield env
    env.close()


def place(env: PistonballEnv, ball_x: float, ball_y: float, piston_y) -> None:
    u = env._raw
    u.ball.position = (ball_x, ball_y)
    for i, y in enumerate(np.broadcast_to(np.asarray(piston_y, float), (env.n_agents,))):
        u.pistonList[i].position = (45 + 40 * i, float(y))
    env._observe()


# ------------------------------------------------------------------------ hand-placed ball
# (ball_x, over-flags for 5 pistons): spans [x-40, x+40] vs [40+40i, 80+40i]
PLACEMENTS = {
    "centred_over_2": (140.0, [0, 1, 1, 1, 0]),
    "touching_wall_left": (80.0, [1, 1, 0, 0, 0]),
    "touching_wall_right": (200.0, [0, 0, 0, 1, 1]),
    "edge_exact_120": (120.0, [0, 1, 1, 0, 0]),       # touching an edge is not overlapping
    "just_right_of_120": (120.5, [0, 1, 1, 1, 0]),    # 0.5 px into piston 3
    "just_left_of_120": (119.5, [1, 1, 1, 0, 0]),     # 0.5 px into piston 0
    "over_0_and_1": (100.0, [1, 1, 1, 0, 0]),
}


@pytest.mark.parametrize("name", list(PLACEMENTS))
def test_over_left_right_flags(env5, name):
    x, over = PLACEMENTS[name]
    place(env5, x, 300.0, PISTON_LOW_Y)
    obs, state = env5.get_obs(), env5.get_state()
    assert obs.shape == (5, 4) and obs.dtype == np.float32
    assert state.shape == (5,) and state.dtype == np.float32
    over = np.array(over, np.float32)
    np.testing.assert_array_equal(obs[:, 0], over)
    np.testing.assert_array_equal(obs[1:, 1], over[:-1])   # left neighbour
    np.testing.assert_array_equal(obs[:-1, 2], over[1:])   # right neighbour
    assert obs[0, 1] == 0 and obs[4, 2] == 0                # walls have no ball flag
    np.testing.assert_array_equal(state, over)              # state = flag 1 per piston
    np.testing.assert_array_equal(obs, expected_flags(5, x, 300.0, np.full(5, PISTON_LOW_Y)))


def test_wall_flags_when_ball_is_over_end_pistons(env5):
    place(env5, 80.0, 300.0, PISTON_LOW_Y)  # over pistons 0, 1
    obs = env5.get_obs()
    assert obs[0].tolist() == [1, 0, 1, 1]  # left of piston 0 is the wall
    place(env5, 200.0, 300.0, PISTON_LOW_Y)  # over pistons 3, 4
    obs = env5.get_obs()
    assert obs[4].tolist() == [1, 1, 0, 1]  # right of piston 4 is the wall


def test_above_flag_needs_ball_visible(env5):
    # all pistons low (top at 486), ball bottom at 440: above every piston ...
    place(env5, 80.0, 400.0, PISTON_LOW_Y)
    # ... but only pistons 0, 1 (over) and 2 (right neighbour over) see it
    np.testing.assert_array_equal(env5.get_obs()[:, 3], [1, 1, 1, 0, 0])
    place(env5, 200.0, 400.0, PISTON_LOW_Y)
    np.testing.assert_array_equal(env5.get_obs()[:, 3], [0, 0, 1, 1, 1])


@pytest.mark.parametrize("ball_y, expected_body, expected_top", [
    # piston bodies 491, 480, 451, 430, 427; tops 5 px higher: 486, 475, 446, 425, 422. The ball's
    # bottom (y + 40) must be smaller (higher on screen) than the reference
    (380.0, [1, 1, 1, 1, 1], [1, 1, 1, 1, 1]),   # bottom 420
    (383.0, [1, 1, 1, 1, 1], [1, 1, 1, 1, 0]),   # bottom 423: above body 427 but not top 422
    (405.5, [1, 1, 1, 0, 0], [1, 1, 1, 0, 0]),   # bottom 445.5 < 446
    (406.0, [1, 1, 1, 0, 0], [1, 1, 0, 0, 0]),   # bottom 446 == top of piston 2: not above it
    (440.0, [1, 0, 0, 0, 0], [1, 0, 0, 0, 0]),   # bottom 480
    (450.0, [1, 0, 0, 0, 0], [0, 0, 0, 0, 0]),   # bottom 490: above body 491, below every top
])
@pytest.mark.parametrize("reference", ["body", "top"])
def test_above_flag_uses_ball_bottom_and_the_reference_height(reference, ball_y, expected_body, expected_top):
    env = PistonballEnv(n_pistons=5, flag4_reference=reference)
    env.reset(seed=0)
    piston_y = np.array([491.0, 480.0, 451.0, 430.0, 427.0])
    place(env, 140.0, ball_y, piston_y)  # visible to all 5 pistons
    obs = env.get_obs()
    env.close()
    np.testing.assert_array_equal(obs[:, 3], expected_body if reference == "body" else expected_top)
    np.testing.assert_array_equal(obs, expected_flags(5, 140.0, ball_y, piston_y, reference))


def test_flags_after_real_steps_match_physics():
    env = PistonballEnv(n_pistons=6)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(40):
        _, term, trunc, _ = env.step(rng.integers(0, 2, 6))
        u = env._raw
        piston_y = np.array([p.position[1] for p in u.pistonList])
        bx, by = u.ball.position
        np.testing.assert_array_equal(env.get_obs(), expected_flags(6, bx, by, piston_y))
        if term or trunc:
            break
    env.close()


# ---------------------------------------------------------------------------- pure functions
def test_ball_over_pistons_pure():
    left = piston_left(4)  # spans [40,80], [80,120], [120,160], [160,200]
    assert ball_over_pistons(100.0, 40.0, left, 40.0).tolist() == [True, True, True, False]
    assert ball_over_pistons(100.0, 10.0, left, 40.0).tolist() == [False, True, False, False]
    assert ball_over_pistons(90.0, 10.0, left, 40.0).tolist() == [False, True, False, False]  # [80,100]: edge
    assert ball_over_pistons(89.0, 10.0, left, 40.0).tolist() == [True, True, False, False]
    assert ball_over_pistons(500.0, 40.0, left, 40.0).tolist() == [False] * 4


def test_flag_observations_pure():
    over = np.array([False, False, True, False, False, True])
    top = np.array([100.0, 100.0, 100.0, 50.0, 100.0, 100.0])
    flags = flag_observations(over, 80.0, top)  # bottom 80: above 100, below 50
    assert flags.dtype == np.float32 and flags.shape == (6, 4)
    np.testing.assert_array_equal(flags[:, 0], [0, 0, 1, 0, 0, 1])
    np.testing.assert_array_equal(flags[:, 1], [0, 0, 0, 1, 0, 0])   # left neighbour over
    np.testing.assert_array_equal(flags[:, 2], [0, 1, 0, 0, 1, 0])   # right neighbour over
    # visible = 1,2,3,4,5; above = all but 3
    np.testing.assert_array_equal(flags[:, 3], [0, 1, 1, 0, 1, 1])
    # walls: over piston 0 does not set anything to its left; over the last one nothing to its right
    edge = flag_observations(np.array([True, False, False, True]), 0.0, np.full(4, 100.0))
    np.testing.assert_array_equal(edge[:, 1], [0, 1, 0, 0])
    np.testing.assert_array_equal(edge[:, 2], [0, 0, 1, 0])


# ----------------------------------------------------------------------------------- rewards
@pytest.mark.parametrize("n_pistons, seed, time_penalty", [(5, 0, -0.25), (8, 1, -0.1), (3, 2, -0.25)])
def test_reward_is_leftward_travel_percentage_plus_time_penalty(n_pistons, seed, time_penalty):
    env = PistonballEnv(n_pistons=n_pistons, time_penalty=time_penalty)
    env.reset(seed=seed)
    u = env._raw
    rng = np.random.default_rng(seed)
    dist0 = u.distance_to_wall_at_game_start
    assert dist0 == u._get_ball_position() - 40
    moved = 0
    for _ in range(125):
        prev = u._get_ball_position()
        r, term, trunc, info = env.step(rng.integers(0, 2, n_pistons))
        curr = u._get_ball_position()
        expected = 100.0 * (prev - curr) / dist0 + (0.0 if term else time_penalty)
        assert r == pytest.approx(expected, abs=1e-9)
        assert isinstance(r, float) and isinstance(term, bool) and isinstance(trunc, bool)
        moved += prev != curr
        if term or trunc:
            break
    assert moved > 0
    env.close()


def test_terminal_step_has_no_time_penalty_and_is_not_truncated():
    """Drive pistons down under/left of the ball until it reaches the wall (5 pistons)."""
    found = False
    for seed in range(20):
        env = PistonballEnv(n_pistons=5, time_penalty=-0.25)
        env.reset(seed=seed)
        u = env._raw
        rng = np.random.default_rng(seed)
        for _ in range(125):
            prev = u._get_ball_position()
            r, term, trunc, _ = env.step(rng.integers(0, 2, 5))
            if term:
                assert not trunc
                curr = u._get_ball_position()
                assert r == pytest.approx(100.0 * (prev - curr) / u.distance_to_wall_at_game_start)
                found = True
                break
            if trunc:
                break
        env.close()
        if found:
            break
    assert found, "no terminated episode in 20 seeds"


def test_same_dynamics_as_pettingzoo_parallel_env():
    from pettingzoo.butterfly.pistonball import pistonball
    n, seed = 5, 7
    ours = PistonballEnv(n_pistons=n, time_penalty=-0.25, n_actions=3)
    ref = pistonball.parallel_env(n_pistons=n, time_penalty=-0.25, continuous=False, max_cycles=125)
    ours.reset(seed=seed)
    ref.reset(seed=seed)
    rng = np.random.default_rng(0)
    for t in range(125):
        a = rng.integers(0, 3, n)
        r, term, trunc, _ = ours.step(a)
        _, rewards, terms, truncs, _ = ref.step({f"piston_{i}": int(a[i]) for i in range(n)})
        assert r == pytest.approx(rewards["piston_0"], abs=1e-12), t
        assert term == terms["piston_0"]
        assert (term or trunc) == (terms["piston_0"] or truncs["piston_0"])
        np.testing.assert_allclose(ours._raw.ball.position, ref.unwrapped.ball.position)
        if term or trunc:
            break
    ours.close()
    ref.close()


# ------------------------------------------------------------------------- terminated / truncated
def test_max_cycles_truncates_not_terminates():
    env = PistonballEnv(n_pistons=5, max_cycles=3)
    assert env.get_env_info().episode_limit == 3
    env.reset(seed=0)
    flags = [env.step(np.zeros(5, int))[1:3] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    env.close()


# ---------------------------------------------------------------------------------- actions
def _piston_ys(env):
    return np.array([p.position[1] for p in env._raw.pistonList])


@pytest.mark.parametrize("n_actions, actions, dy", [
    (2, [0, 1, 0, 1, 1], [4, -4, 4, -4, -4]),   # 0 = down (y + 4), 1 = up (y - 4)
    (3, [0, 1, 2, 2, 0], [4, 0, -4, -4, 4]),    # 0 = down, 1 = stay, 2 = up
])
def test_discrete_actions_move_pistons(n_actions, actions, dy):
    env = PistonballEnv(n_pistons=5, n_actions=n_actions)
    env.reset(seed=0)
    info = env.get_env_info()
    assert info.discrete and info.n_actions == n_actions
    assert env.get_avail_actions().shape == (5, n_actions) and (env.get_avail_actions() == 1).all()
    place(env, 140.0, 200.0, PISTON_LOW_Y - 32)  # mid-height: room to move either way
    before = _piston_ys(env)
    env.step(np.array(actions))
    np.testing.assert_allclose(_piston_ys(env) - before, dy)
    env.close()


def test_continuous_actions_are_clipped():
    env = PistonballEnv(n_pistons=5, continuous=True)
    info = env.get_env_info()
    assert info.action_type == "continuous" and info.n_actions == 1
    assert info.action_low == (-1.0,) and info.action_high == (1.0,)
    assert PistonballEnv.action_type_for({"continuous": True}) == "continuous"
    assert PistonballEnv.action_type_for({}) == "discrete"
    env.reset(seed=0)
    place(env, 140.0, 200.0, PISTON_LOW_Y - 32)
    before = _piston_ys(env)
    env.step(np.array([[5.0], [-5.0], [0.5], [-0.25], [0.0]]))
    # raw: y -= 4 * a, with a clipped to [-1, 1]
    np.testing.assert_allclose(_piston_ys(env) - before, [-4.0, 4.0, -2.0, 1.0, 0.0], atol=1e-5)
    env.close()


def test_bad_n_actions_rejected():
    with pytest.raises(ValueError, match="n_actions"):
        PistonballEnv(n_pistons=5, n_actions=4)


# ------------------------------------------------------------------------------- render, args
@pytest.mark.parametrize("n", [3, 5])
def test_render_frame(n):
    env = PistonballEnv(n_pistons=n)
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (560, 80 + 40 * n, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # something was drawn
    assert env._raw.render_mode is None  # training never renders
    env.close()


def test_unknown_env_arg_is_value_error_naming_it():
    with pytest.raises(ValueError, match="bogus_key"):
        PistonballEnv.from_args({"n_pistons": 5, "bogus_key": 1})


def test_env_info_shapes():
    env = PistonballEnv.from_args({"n_pistons": 7, "max_cycles": 50})
    info = env.get_env_info()
    assert (info.n_agents, info.obs_shape, info.state_shape, info.episode_limit) == (7, 4, 7, 50)
    obs, state = env.reset(seed=0)
    assert obs.shape == (7, 4) and state.shape == (7,)
    env.close()
