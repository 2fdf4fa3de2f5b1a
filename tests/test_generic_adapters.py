"""The generic adapters (SPEC §2.4): ``gym_split`` (a Gymnasium Box-action env split into agents)
and ``pettingzoo`` (any PettingZoo ParallelEnv)."""
from __future__ import annotations

import json
import sys
import types
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.test import parallel_api_test

from conftest import run_main, sacred_run_dirs, start_main
from decomarl.envs.gym_split import GymSplitEnv
from decomarl.envs.pettingzoo_env import PettingZooEnv
from decomarl.envs.single_agent_view import SingleAgentView

try:
    import Box2D  # noqa: F401 - pettingzoo[sisl] (pip install -e '.[sisl]')
    HAVE_SISL = True
except ImportError:
    HAVE_SISL = False
needs_sisl = pytest.mark.skipif(not HAVE_SISL, reason="multiwalker needs the sisl extra (Box2D): pip install -e '.[sisl]'")

MULTIWALKER = {"env": "pettingzoo.sisl.multiwalker_v10",
               "kwargs": {"n_walkers": 3, "max_cycles": 60, "terminate_on_fall": False, "remove_on_fall": True}}
KAZ = {"env": "pettingzoo.butterfly.knights_archers_zombies_v11",
       "kwargs": {"max_cycles": 60, "line_death": True}}  # discrete, vector observations; agents die
PZ_CASES = [pytest.param(MULTIWALKER, id="multiwalker", marks=needs_sisl), pytest.param(KAZ, id="kaz")]


# ------------------------------------------------------------------ a toy ParallelEnv
class ToyParallel(ParallelEnv):
    """3 agents; ``b`` leaves (terminated) after ``leave_at`` steps, the others go on until
    ``max_cycles`` (truncated) or all terminate at ``end_at``. Records the actions it receives."""

    metadata = {"name": "toy_v0"}

    def __init__(self, max_cycles: int = 5, leave_at: int = 2, end_at: int = 0, action: str = "box") -> None:
        self.possible_agents = ["a", "b", "c"]
        self.max_cycles, self.leave_at, self.end_at = max_cycles, leave_at, end_at
        self._obs_spaces = {"a": spaces.Box(-10, 10, (2,)), "b": spaces.Box(-10, 10, (3,)),
                            "c": spaces.Box(-10, 10, (2, 2))}  # padded to 4, c flattened
        if action == "box":
            self._act_spaces = {a: spaces.Box(-1, 1, (2,)) for a in self.possible_agents}
        elif action == "multidiscrete":
            self._act_spaces = {a: spaces.MultiDiscrete([2, 3]) for a in self.possible_agents}
        else:  # mixed kinds
            self._act_spaces = {"a": spaces.Discrete(3), "b": spaces.Box(-1, 1, (2,)), "c": spaces.Discrete(3)}
        self.received: list[dict] = []

    def observation_space(self, agent):
        return self._obs_spaces[agent]

    def action_space(self, agent):
        return self._act_spaces[agent]

    def _obs(self, agents):
        return {a: np.full(self._obs_spaces[a].shape, self.t + 1 + i, dtype=np.float32)
                for i, a in enumerate(self.possible_agents) if a in agents}

    def reset(self, seed=None, options=None):
        self.agents = self.possible_agents[:]
        self.t = 0
        self.received = []
        return self._obs(self.agents), {a: {} for a in self.agents}

    def step(self, actions):
        self.received.append({k: np.asarray(v).copy() for k, v in actions.items()})
        assert set(actions) <= set(self.agents), f"action for a departed agent: {set(actions) - set(self.agents)}"
        self.t += 1
        acting = self.agents[:]
        rew = {a: float(i + 1) for i, a in enumerate(self.possible_agents) if a in acting}  # a 1, b 2, c 3
        term = {a: False for a in acting}
        trunc = {a: False for a in acting}
        if "b" in acting and self.t >= self.leave_at:
            term["b"] = True
        if self.end_at and self.t >= self.end_at:
            term = {a: True for a in acting}
        elif self.t >= self.max_cycles:
            trunc = {a: not term[a] for a in acting}
        obs = self._obs(acting)
        self.agents = [a for a in acting if not (term[a] or trunc[a])]
        return obs, rew, term, trunc, {a: {} for a in acting}


@pytest.fixture
def toy_module(monkeypatch):
    """A module ``decomarl_toy_pz`` whose ``parallel_env(**kwargs)`` builds a ToyParallel."""
    mod = types.ModuleType("decomarl_toy_pz")
    mod.parallel_env = lambda **kw: ToyParallel(**kw)
    monkeypatch.setitem(sys.modules, "decomarl_toy_pz", mod)
    return "decomarl_toy_pz"


def random_actions(env: PettingZooEnv, rng: np.random.Generator) -> np.ndarray:
    """Per-agent actions sampled from the wrapped env's own action spaces (seeded), in our layout."""
    info = env.get_env_info()
    par = env.par_env
    out = np.zeros((info.n_agents, 1 if info.discrete else info.n_actions))
    for i, name in enumerate(env.agents):
        space = par.action_space(name)
        space.seed(int(rng.integers(2 ** 31)))
        a = np.asarray(space.sample(), dtype=np.float64).reshape(-1)
        out[i] = a - (space.start if info.discrete else 0)
    return out.astype(np.int64)[:, 0] if info.discrete else out


# ----------------------------------------------------------------------- pettingzoo
@pytest.mark.parametrize("args", PZ_CASES + [pytest.param("toy", id="toy")])
def test_parallel_api_test_passes_on_the_wrapped_env(args, toy_module):
    """PettingZoo's own API test on the very ParallelEnv our adapter built from env_args."""
    args = {"env": toy_module} if args == "toy" else args
    env = PettingZooEnv.from_args(args)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_api_test(env.par_env, num_cycles=60)
    env.close()


@pytest.mark.parametrize("args", PZ_CASES)
def test_pettingzoo_episodes_run_to_the_end(args):
    """Episodes with actions sampled from the env's spaces run until terminated/truncated, with
    fixed shapes and finite values; agents that leave are masked (zeros), not crashed on."""
    env = PettingZooEnv.from_args(args)
    info = env.get_env_info()
    assert info.n_agents == (3 if "multiwalker" in args["env"] else 4)
    assert info.action_type == ("continuous" if "multiwalker" in args["env"] else "discrete")
    assert PettingZooEnv.action_type_for(args) == info.action_type
    rng = np.random.default_rng(0)
    departed_seen = False
    for ep in range(2):
        obs, state = env.reset(seed=ep)
        assert obs.shape == (info.n_agents, info.obs_shape) and state.shape == (info.state_shape,)
        gone = np.zeros(info.n_agents, dtype=bool)
        for t in range(info.episode_limit):
            r, term, trunc, _ = env.step(random_actions(env, rng))
            obs, state = env.get_obs(), env.get_state()
            assert obs.shape == (info.n_agents, info.obs_shape) and state.shape == (info.state_shape,)
            assert np.isfinite(r) and np.isfinite(obs).all() and np.isfinite(state).all()
            assert not (term and trunc)
            assert np.all(obs[gone] == 0), "an agent that left earlier must observe zeros"
            gone |= ~env.alive
            if term or trunc:
                break
            departed_seen |= bool(gone.any())
        assert term or trunc, f"episode {ep} did not end within episode_limit {info.episode_limit}"
        assert not env.alive.any()
        assert env.get_avail_actions().shape == (info.n_agents, info.n_actions)
    assert departed_seen, "no agent left early in these episodes: the masking path was not exercised"
    env.close()


@pytest.mark.parametrize("reward", ["sum", "mean"])
def test_pettingzoo_masks_a_departed_agent(toy_module, reward):
    env = PettingZooEnv.from_args({"env": toy_module, "kwargs": {"max_cycles": 4, "leave_at": 2},
                                   "reward": reward})
    info = env.get_env_info()
    assert (info.n_agents, info.obs_shape, info.n_actions, info.episode_limit) == (3, 4, 2, 4)
    assert info.state_shape == 12  # no state(): the padded observations one after the other
    obs, state = env.reset()
    np.testing.assert_array_equal(obs, [[1, 1, 0, 0], [2, 2, 2, 0], [3, 3, 3, 3]])
    np.testing.assert_array_equal(state, obs.reshape(-1))
    acts = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    results = [env.step(acts) for _ in range(4)]  # b leaves after step 2, the rest truncated at 4
    par = env.par_env
    assert [sorted(a) for a in par.received] == [["a", "b", "c"]] * 2 + [["a", "c"]] * 2  # b's actions dropped
    np.testing.assert_allclose(par.received[0]["b"], [0.3, 0.4], rtol=1e-6)
    rewards = [r for r, *_ in results]
    assert rewards == ([6.0, 6.0, 4.0, 4.0] if reward == "sum" else [2.0, 2.0, 2.0, 2.0])
    assert [(te, tr) for _, te, tr, _ in results] == [(False, False)] * 3 + [(False, True)]
    obs = env.get_obs()
    np.testing.assert_array_equal(obs, [[5, 5, 0, 0], [0, 0, 0, 0], [7, 7, 7, 7]])  # b masked; a, c: the last obs
    assert not env.alive.any()
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(acts)
    # the departed agent's row is masked on the step after it left, and alive says so
    env.reset()
    env.step(acts)
    env.step(acts)
    assert env.alive.tolist() == [True, False, True]
    np.testing.assert_array_equal(env.get_obs()[1], [4, 4, 4, 0])  # the step it leaves on shows its last obs
    env.step(acts)
    assert np.all(env.get_obs()[1] == 0) and np.all(env.get_state()[4:8] == 0)


def test_pettingzoo_all_terminated_is_terminated_not_truncated(toy_module):
    env = PettingZooEnv.from_args({"env": toy_module, "kwargs": {"max_cycles": 10, "leave_at": 1, "end_at": 3}})
    env.reset()
    out = [env.step(np.zeros((3, 2))) for _ in range(3)]
    assert [(te, tr) for _, te, tr, _ in out] == [(False, False), (False, False), (True, False)]


def test_pettingzoo_bad_env_args_are_one_line_errors(toy_module):
    cases = [({"env": toy_module, "kwargs": {"action": "multidiscrete"}}, "env_args.env:.*MultiDiscrete"),
             ({"env": toy_module, "kwargs": {"action": "mixed"}}, "env_args.env:.*Box.*Discrete"),
             ({"env": "no_such_module_xyz"}, "env_args.env: cannot import"),
             ({"env": "pettingzoo.sisl.pursuit_v4"}, r"cannot import.*available in pettingzoo.sisl: .*pursuit_v6"),
             ({"env": "json"}, "env_args.env: module 'json' has no parallel_env"),
             ({"env": toy_module, "kwargs": {"nope": 1}}, "env_args.kwargs:"),
             ({"env": toy_module, "reward": "max"}, "env_args.reward:"),
             ({"env": toy_module, "colour": 1}, "env_args.colour: unknown key")]
    for args, pattern in cases:
        with pytest.raises(ValueError, match=pattern) as e:
            PettingZooEnv.from_args(args)
        assert "\n" not in str(e.value)


# KAZ v11 never resets its zombie-spawn counter on reset(), so an episode depends on the lengths of
# the episodes before it; 20-step episodes with spawn_delay 5 leave that counter at 0.
KAZ_RNG = {"env": KAZ["env"], "kwargs": {"max_cycles": 100, "spawn_delay": 5}}


@pytest.mark.parametrize("args", [PZ_CASES[0], pytest.param(KAZ_RNG, id="kaz")])
def test_pettingzoo_rng_state_round_trip(args):
    """rng_state (JSON-plain) restored onto the same env or a fresh one gives the same unseeded
    episode (observations and rewards) for the same actions."""
    def episode(env, n=20):
        obs, _ = env.reset()
        rng, out = np.random.default_rng(7), [obs]
        for _ in range(n):
            r, te, tr, _ = env.step(random_actions(env, rng))
            out.append(np.append(env.get_obs().ravel(), r))
            if te or tr:
                break
        return out

    env = PettingZooEnv.from_args(args)
    env.reset(seed=3)
    episode(env)
    state = json.loads(json.dumps(env.rng_state()))
    assert state["generators"], "no random generator found"
    first = episode(env)
    env.set_rng_state(state)
    again = episode(env)
    fresh = PettingZooEnv.from_args(args)
    fresh.set_rng_state(state)
    restored = episode(fresh)
    other = episode(env)  # not restored: a different episode
    for a, b in ((first, again), (first, restored)):
        assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not (len(other) == len(first) and all(np.array_equal(x, y) for x, y in zip(first, other)))
    env.close()
    fresh.close()


def test_pettingzoo_render_gives_rgb_frames():
    env = PettingZooEnv.from_args({**KAZ, "render_mode": "rgb_array"})
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    plain = PettingZooEnv.from_args(KAZ)
    with pytest.raises(RuntimeError, match="render_mode"):
        plain.render()


# ------------------------------------------------------------------------ gym_split
def rollout_pair(env_id: str, ours, n: int, seed: int = 0, scale: float = 1.0, to_ours=None):
    """Step the original env and ``ours`` with the same actions; return the two lists of
    (obs, reward, terminated, truncated)."""
    orig = gymnasium.make(env_id)
    o_ref, _ = orig.reset(seed=seed)
    _, s = ours.reset(seed=seed)
    np.testing.assert_array_equal(s, np.asarray(o_ref, np.float32))
    orig.action_space.seed(seed + 1)
    ref, got = [], []
    for _ in range(n):
        a = (orig.action_space.sample() * scale).astype(orig.action_space.dtype)
        o, r, te, tr, _ = orig.step(a)
        ref.append((np.asarray(o, np.float32), r, te, tr))
        r2, te2, tr2, _ = ours.step(to_ours(a))
        got.append((ours.get_state(), r2, te2, tr2))
        if te or tr:
            break
    orig.close()
    return ref, got


def assert_same(ref, got):
    assert len(ref) == len(got)
    for (o, r, te, tr), (o2, r2, te2, tr2) in zip(ref, got):
        np.testing.assert_array_equal(o, o2)
        assert (r, te, tr) == (r2, te2, tr2)


def test_gym_split_default_partition_steps_as_the_original_env():
    env = GymSplitEnv.from_args({"id": "Swimmer-v5"})
    info = env.get_env_info()
    assert (info.n_agents, info.n_actions, info.obs_shape, info.state_shape, info.episode_limit) == (2, 1, 8, 8, 1000)
    assert info.action_type == "continuous" and info.action_low == (-1.0,) and info.action_high == (1.0,)
    ref, got = rollout_pair("Swimmer-v5", env, 30, to_ours=lambda a: a.reshape(2, 1))
    assert_same(ref, got)
    np.testing.assert_array_equal(env.get_obs(), np.repeat(env.get_state()[None], 2, axis=0))
    # our own time limit: a truncation, not a terminal state
    short = GymSplitEnv.from_args({"id": "Swimmer-v5", "max_episode_steps": 5})
    assert short.get_env_info().episode_limit == 5
    short.reset(seed=0)
    ends = [short.step(np.zeros((2, 1)))[1:3] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]
    short.close()
    # the single-agent view: the concatenated action is the original env's action
    view = SingleAgentView(GymSplitEnv.from_args({"id": "Swimmer-v5"}))
    vinfo = view.get_env_info()
    assert (vinfo.n_agents, vinfo.n_actions, vinfo.action_low, vinfo.action_high) == (1, 2, (-1.0, -1.0), (1.0, 1.0))
    ref, got = [], []
    orig = gymnasium.make("Swimmer-v5")
    orig.reset(seed=5)
    view.reset(seed=5)
    orig.action_space.seed(6)
    for _ in range(20):
        a = orig.action_space.sample()
        o, r, te, tr, _ = orig.step(a)
        ref.append((np.asarray(o, np.float32), r, te, tr))
        r2, te2, tr2, _ = view.step(a[None])
        got.append((view.get_obs()[0], r2, te2, tr2))
    assert_same(ref, got)
    view.close()
    env.close()


def test_gym_split_partition_maps_back_to_the_env_order():
    env = GymSplitEnv.from_args({"id": "Hopper-v5", "partition": [[2, 0], [1]]})
    info = env.get_env_info()
    assert (info.n_agents, info.n_actions, info.action_low, info.action_high) == (2, 2, (-1.0, -1.0), (1.0, 1.0))
    assert env.action_dims == [2, 1]
    # agent 0 holds dims 2 and 0, agent 1 dim 1; agent 1's second entry is padding, ignored
    np.testing.assert_allclose(env.global_action(np.array([[0.1, 0.2], [0.3, 0.9]])), [0.2, 0.3, 0.1], rtol=1e-6)
    np.testing.assert_allclose(env.global_action([[0.1, 0.2], [0.3]]), [0.2, 0.3, 0.1], rtol=1e-6)
    np.testing.assert_allclose(env.agent_actions([0.2, 0.3, 0.1]), [[0.1, 0.2], [0.3, 0.0]], rtol=1e-6)
    # large random actions make the hopper fall: a true terminal state, not a time-limit cut
    ref, got = rollout_pair("Hopper-v5", env, 1000, seed=1, to_ours=env.agent_actions)
    assert_same(ref, got)
    assert got[-1][2] and not got[-1][3] and len(got) < 1000
    env.close()


def test_gym_split_obs_slices_and_rescaled_bounds():
    class Bounds(gymnasium.Env):
        """Action dims with different bounds; the observation is the last action."""
        observation_space = spaces.Box(-10, 10, (3,), np.float32)
        action_space = spaces.Box(np.array([-1, -2, 0], np.float32), np.array([1, 4, 10], np.float32))

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            return np.zeros(3, np.float32), {}

        def step(self, action):
            return np.asarray(action, np.float32), float(np.sum(action)), False, False, {}

    gymnasium.register("DecomarlTestBounds-v0", entry_point=Bounds, max_episode_steps=7)
    env = GymSplitEnv.from_args({"id": "DecomarlTestBounds-v0", "partition": [[0, 1], [2]],
                                 "obs_slices": [[0, 1, 2], [2]]})
    info = env.get_env_info()
    assert (info.n_actions, info.action_low, info.action_high, info.episode_limit) == (2, (-1.0, -1.0), (1.0, 1.0), 7)
    assert (info.obs_shape, info.state_shape) == (3, 3)
    env.reset(seed=0)
    env.step(np.array([[-1.0, 1.0], [0.0, 0.5]]))  # -> low of dim 0, high of dim 1, middle of dim 2
    np.testing.assert_allclose(env.get_state(), [-1.0, 4.0, 5.0])
    np.testing.assert_allclose(env.get_obs(), [[-1.0, 4.0, 5.0], [5.0, 0.0, 0.0]])
    np.testing.assert_allclose(env.agent_actions([-1.0, 4.0, 5.0]), [[-1.0, 1.0], [0.0, 0.0]])


GYM_SPLIT_ERRORS = [
    ("missing index", ["env_args.id=Swimmer-v5", "env_args.partition=[[0]]"], "env_args.partition: action indices [1]"),
    ("duplicate", ["env_args.id=Swimmer-v5", "env_args.partition=[[0,1],[1]]"], "env_args.partition: index 1 appears"),
    ("out of range", ["env_args.id=Swimmer-v5", "env_args.partition=[[0],[1,2]]"], "env_args.partition: index 2"),
    ("fractional", ["env_args.id=Swimmer-v5", "env_args.partition=[[0.5],[1]]"], "env_args.partition: group 0 holds 0.5"),
    ("discrete space", ["env_args.id=CartPole-v1"], "env_args.id: CartPole-v1 has a Discrete action space"),
    ("unknown id", ["env_args.id=NoSuchEnv-v0"], "env_args.id: unknown Gymnasium env 'NoSuchEnv-v0'"),
]


@pytest.mark.slow  # six main.py processes; test_gym_split_other_bad_env_args_are_one_line_errors checks the messages in-process
def test_gym_split_bad_env_args_end_main_with_one_line(tmp_path):
    """Through ``src/main.py`` (config validation builds the env): exit code 2, one stderr line
    naming the env_args key. The six processes run two at a time."""
    cases = list(GYM_SPLIT_ERRORS)
    results = {}
    while cases:
        batch, cases = cases[:2], cases[2:]
        procs = [(name, expect, start_main(["--config=jad3", "--env-config=gym_split", "with", *args], str(tmp_path)))
                 for name, args, expect in batch]
        for name, expect, p in procs:
            out, err = p.communicate(timeout=120)
            results[name] = (p.returncode, err, expect)
    for name, (rc, err, expect) in results.items():
        lines = err.strip().splitlines()
        assert rc == 2, f"{name}: rc={rc}\n{err[-2000:]}"
        assert len(lines) == 1, f"{name}: stderr is not one line:\n{err[-2000:]}"
        assert lines[0].startswith("decomarl: error: ") and expect in lines[0], f"{name}: {lines[0]}"
    assert not (tmp_path / "results").exists()


def test_gym_split_other_bad_env_args_are_one_line_errors():
    cases = [({"partition": []}, "env_args.partition"), ({"partition": [[0], []]}, "env_args.partition: group 1"),
             ({"partition": [[0, True]]}, "env_args.partition"),
             ({"obs_slices": [[0]]}, "env_args.obs_slices"), ({"obs_slices": [[0], [99]]}, "env_args.obs_slices"),
             ({"kwargs": {"nope": 1}}, "env_args.kwargs:"), ({"kwargs": 3}, "env_args.kwargs:"),
             ({"max_episode_steps": -1}, "env_args.max_episode_steps"), ({"colour": 1}, "env_args.colour: unknown key")]
    for extra, pattern in cases:
        with pytest.raises(ValueError, match=pattern) as e:
            GymSplitEnv.from_args({"id": "Swimmer-v5", **extra})
        assert "\n" not in str(e.value), str(e.value)


def test_gym_split_rng_state_round_trip():
    env = GymSplitEnv.from_args({"id": "Swimmer-v5"})
    env.reset(seed=11)
    state = json.loads(json.dumps(env.rng_state()))
    first, _ = env.reset()
    second, _ = env.reset()
    assert not np.array_equal(first, second)
    env.set_rng_state(state)
    np.testing.assert_array_equal(env.reset()[0], first)
    fresh = GymSplitEnv.from_args({"id": "Swimmer-v5"})
    fresh.set_rng_state(state)
    np.testing.assert_array_equal(fresh.reset()[0], first)
    np.testing.assert_array_equal(fresh.reset()[0], second)
    env.close()
    fresh.close()


@pytest.mark.parametrize("args, key, want", [
    (["--env-config=pettingzoo", "with", "env_args.env=pettingzoo.sisl.multiwalker_v10",
      "env_args.kwargs.n_walkers=3", "env_args.kwargs.max_cycles=50"], "kwargs", {"n_walkers": 3, "max_cycles": 50}),
    (["--env-config=gym_split", "with", "env_args.id=HalfCheetah-v5", "env_args.partition=[[0,1,2],[3,4,5]]",
      "env_args.kwargs.ctrl_cost_weight=0.2", "env_args.max_episode_steps=50"], "kwargs", {"ctrl_cost_weight": 0.2}),
], ids=["pettingzoo", "gym_split"])
def test_main_takes_env_kwargs_key_by_key(tmp_path, args, key, want):
    """``with env_args.kwargs.<name>=<value>`` under a YAML ``kwargs: null`` reaches the env (Sacred
    would refuse a key its config lacks)."""
    res = tmp_path / "res"
    r = run_main(["--config=jad3", *args, "t_max=200", "batch_size_run=1", "test_nepisode=1", "save_model=False",
                  "use_tqdm=False", f"local_results_path={res}"], cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    (run,) = sacred_run_dirs(str(res))
    assert json.loads(Path(run, "config.json").read_text())["env_args"][key] == want
