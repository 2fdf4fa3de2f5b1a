"""Settings of the thesis's saved configurations that the framework exposes as keys: Adam's ε per
optimiser, the action penalty after tanh, the phase of the policy delay, where the σ decay starts,
the time penalty on the last step, updates saved up until an episode ends, test seeding, and the
step count the ε schedule reads during an episode."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from decomarl.envs.pistonball import PistonballEnv
from decomarl.learners.q_learner import QLearner
from decomarl.registry import controllers, learners, runners
from decomarl.runners.episode_runner import test_seeds as seeds_of
from decomarl.utils.schedules import sigma_schedule

from conftest import RecordingLogger, make_cfg, train_in_process

CONT = {"env_args.n_pistons": 3, "compile": False}


def _learner(alg: str, env: str, overrides: dict):
    from decomarl.runners.make_env import make_env
    cfg = make_cfg(alg, env, overrides)
    env_ = make_env(cfg)
    info = env_.get_env_info()
    env_.close()
    mac = controllers.get(cfg.mac)(info, cfg)
    return learners.get(cfg.learner)(mac, info, cfg), cfg


def _eps(optimiser: torch.optim.Optimizer) -> float:
    return optimiser.param_groups[0]["eps"]


def test_adam_epsilon_per_optimiser_falls_back_to_optimizer_epsilon():
    jad3, _ = _learner("jad3", "pistonball_continuous",
                       {**CONT, "optimizer_epsilon": 1e-6, "actor_optimizer_epsilon": 0.01,
                        "critic_optimizer_epsilon": None})
    assert (_eps(jad3.actor_optimiser), _eps(jad3.critic_optimiser)) == (0.01, 1e-6)
    plain, _ = _learner("facmac", "pistonball_continuous", CONT)
    assert (_eps(plain.actor_optimiser), _eps(plain.critic_optimiser)) == (1e-8, 1e-8)  # PyTorch's default
    qmix, _ = _learner("qmix", "pistonball", {"env_args.n_pistons": 3, "optimizer_epsilon": 0.001})
    assert isinstance(qmix, QLearner) and _eps(qmix.optimiser) == 0.001


def test_actions_regularization_penalises_the_squashed_action_not_z():
    learner, _ = _learner("jad3", "pistonball_continuous", {**CONT, "actions_regularization": 1e-3})
    z = torch.tensor([[[3.0], [-0.5], [0.0]]])  # (B=1, N=3, A=1)
    objective = torch.zeros(1, 3)
    want = 1e-3 * torch.tanh(z).pow(2).mean()
    assert torch.allclose(learner.actor_loss(objective, z), want)
    both, _ = _learner("jad3", "pistonball_continuous", {**CONT, "actions_regularization": 1e-3, "actor_preact_reg": 0.1})
    assert torch.allclose(both.actor_loss(objective, z), want + 0.1 * z.pow(2).mean())


@pytest.mark.parametrize("first, due", [(False, [False, True, False, True, False, True]),
                                        (True, [True, False, True, False, True, False])])
def test_policy_delay_phase(first, due):
    learner, _ = _learner("jad3", "pistonball_continuous", {**CONT, "policy_delay": 2, "policy_delay_first": first})
    got = []
    for k in range(1, 7):  # after critic update k
        learner.n_critic_updates = k
        got.append(learner.actor_update_due())
    assert got == due


@pytest.mark.parametrize("mode, at", [("zero", {0: 0.2, 500: 0.125, 1000: 0.05, 1500: 0.05}),
                                      ("zero_plus_start", {0: 0.2, 750: 0.125, 1500: 0.05}),
                                      ("after_start", {0: 0.2, 500: 0.2, 1000: 0.125, 1500: 0.05})])
def test_sigma_schedule_origin(mode, at):
    cfg = make_cfg("jad3", "pistonball_continuous",
                   {**CONT, "sigma_anneal_time": 1000, "start_steps": 500, "sigma_schedule": mode})
    sched = sigma_schedule(0.2, 0.05, cfg)
    for t, sigma in at.items():
        assert sched(t) == pytest.approx(sigma), t


def test_time_penalty_on_the_terminating_step_is_a_choice():
    """Same seed, same actions: the rewards agree on every step but the one that ends the
    episode, where time_penalty_on_end adds the −0.25."""
    envs = [PistonballEnv(n_pistons=5, time_penalty=-0.25, time_penalty_on_end=on) for on in (False, True)]
    rng = np.random.default_rng(0)
    for seed in range(20):
        for e in envs:
            e.reset(seed=seed)
        done, diffs = False, []
        while not done:
            a = rng.integers(0, 2, 5)
            (r0, t0, tr0, _), (r1, t1, tr1, _) = (e.step(a) for e in envs)
            assert (t0, tr0) == (t1, tr1)
            diffs.append(r1 - r0)
            done = t0 or tr0
        if t0:  # the ball reached the wall
            assert diffs[:-1] == [0.0] * (len(diffs) - 1) and diffs[-1] == pytest.approx(-0.25)
            return
    pytest.fail("no episode terminated within 20 seeds")


@pytest.mark.parametrize("schedule, rounds, want", [
    ("round", [(1, False), (1, False), (1, True), (1, False)], [1, 1, 1, 1]),
    ("episode", [(1, False), (1, False), (1, True), (1, False)], [0, 0, 3, 0]),
])
def test_update_schedule_saves_updates_until_an_episode_ends(schedule, rounds, want):
    from decomarl.training.trainer import Trainer
    cfg = make_cfg("jad3", "pistonball_continuous", {**CONT, "update_schedule": schedule, "learning_starts": 0})
    exp = Trainer(cfg, RecordingLogger(), None)
    try:
        assert [exp.updates_earned(n, ended) for n, ended in rounds] == want
        exp.runner.t_env = 0
        late = make_cfg("jad3", "pistonball_continuous", {**CONT, "update_schedule": schedule, "learning_starts": 10})
        exp.cfg = late
        exp.loop.owed_updates = 0
        assert exp.updates_earned(5, True) == 0  # before learning_starts: none, and none saved up
        assert exp.loop.owed_updates == 0
    finally:
        exp.close()


def test_test_seeding_first_runs_one_seeded_sequence():
    each = make_cfg("qmix", "pistonball", {"test_nepisode": 4})
    first = make_cfg("qmix", "pistonball", {"test_nepisode": 4, "test_seeding": "first"})
    assert seeds_of(each) == [1_000_000, 1_000_001, 1_000_002, 1_000_003]
    assert seeds_of(first) == [1_000_000, None, None, None]


def test_test_seeding_first_runs_the_episodes_one_after_another_on_one_env():
    """The parallel runner's test phase with test_seeding first equals one env reset with
    test_seed once and then reset unseeded (the thesis's test loop); with test_seeding each,
    the episodes after the first differ (other seeds)."""
    from decomarl.runners.make_env import make_env
    results, mac = {}, None
    for seeding in ("first", "each"):
        cfg = make_cfg("jad3", "pistonball_continuous", {**CONT, "test_nepisode": 4, "test_seeding": seeding})
        r = runners.get("parallel")(cfg)
        mac = mac or controllers.get(cfg.mac)(r.info, cfg)
        r.setup(mac)
        results[seeding] = r.run_tests()
        r.close()
    env, returns = make_env(cfg), []
    for s in seeds_of(make_cfg("jad3", "pistonball_continuous", {**CONT, "test_nepisode": 4, "test_seeding": "first"})):
        obs, _ = env.reset(seed=s)
        total, done, steps = 0.0, False, 0
        while not done:
            with torch.no_grad():
                a = mac(torch.from_numpy(obs).float().unsqueeze(0))[0].numpy()
            r_, term, trunc, _ = env.step(a)
            obs, total, steps = env.get_obs(), total + r_, steps + 1
            done = term or trunc or steps >= env.get_env_info().episode_limit
        returns.append(total)
    env.close()
    assert results["first"]["test_return_mean"] == pytest.approx(float(np.mean(returns)), abs=1e-4)  # float32 sums
    assert results["each"]["test_return_mean"] != pytest.approx(results["first"]["test_return_mean"])


@pytest.mark.parametrize("per_approx", [False, True])
def test_critic_clip_per_approximation(per_approx):
    """Approximation 1's gradient has norm 10 and approximation 2's 0.1; clip 1: one clip scales
    both by 1/10, a clip per approximation brings the first to 1 and leaves the second alone."""
    learner, _ = _learner("jad3", "pistonball_continuous",
                          {**CONT, "critic_clip_per_approximation": per_approx, "critic_grad_norm_clip": 1.0})
    w = learner.critic_weights
    parts = w.copy_index(2)
    assert parts.numel() == w.flat.numel() and int((parts == 0).sum()) == w.flat.numel() // 2
    g = torch.where(parts == 0, 1.0, 0.01)
    g[parts == 0] *= 10 / g[parts == 0].norm()
    g[parts == 1] *= 0.1 / g[parts == 1].norm()
    w.flat.grad.copy_(g)
    if per_approx:
        w.clip_grad_norm_per_part_(1.0, learner.critic_parts)
        want = (1.0, 0.1)
    else:
        w.clip_grad_norm_(1.0)
        total = (10 ** 2 + 0.1 ** 2) ** 0.5
        want = (10 / total, 0.1 / total)
    got = tuple(float(w.flat.grad[parts == j].norm()) for j in (0, 1))
    assert got == pytest.approx(want, rel=1e-4)
    # the per-approximation index follows the copy axis: the first copy of each critic layer is part 0
    fc1 = learner.critic.fc1.weight
    assert torch.equal(parts[:fc1.numel()].view_as(fc1)[:, 0, 0], torch.tensor([0, 1]))


def test_test_seed_null_starts_from_the_run_seed():
    cfg = make_cfg("qmix", "pistonball", {"test_nepisode": 3, "test_seed": None, "seed": 7})
    assert seeds_of(cfg) == [7, 8, 9]
    first = make_cfg("qmix", "pistonball", {"test_nepisode": 3, "test_seed": None, "seed": 7, "test_seeding": "first"})
    assert seeds_of(first) == [7, None, None]


class _ClockRecorder:
    """A controller that records the t_env each action is chosen at (all pistons down: discrete 0,
    or a continuous action of 0)."""

    def __init__(self, n_agents: int, action_dims: int | None) -> None:
        self.n_agents, self.action_dims, self.seen = n_agents, action_dims, []

    def init_hidden(self, batch_size: int) -> None:
        pass

    def select_actions(self, obs, avail, t_env, test_mode):
        self.seen.append((t_env, test_mode))
        if self.action_dims is None:
            return torch.zeros(obs.shape[0], self.n_agents, dtype=torch.long)
        return torch.zeros(obs.shape[0], self.n_agents, self.action_dims)


@pytest.mark.parametrize("alg, env", [("qmix", "pistonball"), ("jad3", "pistonball_continuous")],
                         ids=["episode_runner", "parallel_runner"])
@pytest.mark.parametrize("clock", ["episode", "step"])
def test_exploration_clock_is_read_per_episode_or_per_step(alg, env, clock):
    cfg = make_cfg(alg, env, {"env_args.n_pistons": 3, "exploration_clock": clock, "test_nepisode": 1,
                              "batch_size_run": 1})
    runner = runners.get(cfg.runner)(cfg)
    try:
        mac = _ClockRecorder(3, None if runner.info.action_type == "discrete" else runner.info.n_actions)
        runner.setup(mac)
        runner.run(test_mode=False)
        first_length = runner.t_env
        runner.run(test_mode=False)
        second_length = runner.t_env - first_length
        seen = [t for t, _ in mac.seen]
        if clock == "episode":
            assert seen == [0] * first_length + [first_length] * second_length
        else:
            assert seen == list(range(first_length + second_length))
        mac.seen.clear()
        runner.run_tests()  # test episodes always read the count the run is at
        assert {t for t, _ in mac.seen} == {runner.t_env} and all(test for _, test in mac.seen)
    finally:
        runner.close()


@pytest.mark.parametrize("extra", [False, True])
def test_extra_update_on_termination_counts_the_terminal_slot(extra, monkeypatch):
    """A real run on Hopper (random actions fall within ~100 steps, so episodes terminate):
    updates = transitions (+ terminated episodes with the key), as the thesis's L + 1."""
    import decomarl.training.trainer as run_module
    from decomarl.runners import parallel_runner

    updates, terminated, samples = [], [], []
    real_get, real_run = run_module.learners.get, parallel_runner.ParallelRunner.run

    def recording(name):
        class Recording(real_get(name)):
            def train(self, batch, t_env):
                updates.append(t_env)
                return super().train(batch, t_env)
        return Recording

    def run(self, test_mode=False):
        data, rets = real_run(self, test_mode)
        if not test_mode:
            terminated.append(int(np.sum(data.terminated)))
            samples.append(data.n_samples)
        return data, rets

    monkeypatch.setattr(run_module.learners, "get", recording)
    monkeypatch.setattr(parallel_runner.ParallelRunner, "run", run)
    cfg = make_cfg("jad3", "gym_split", {"env_args.id": "Hopper-v5", "batch_size": 8, "start_steps": 0,
                                         "learning_starts": 0, "t_max": 400, "test_nepisode": 1,
                                         "test_interval": 10_000, "log_interval": 10_000, "use_tqdm": False,
                                         "save_model": False, "compile": False, "update_schedule": "round", "batch_size_run": 1,
                                         "updates_per_round": 0,
                                         "extra_update_on_termination": extra})
    train_in_process(cfg)
    assert sum(terminated) >= 2  # the test has episodes to count
    assert samples[0] >= int(cfg.batch_size)  # so every round's updates happen
    assert len(updates) == sum(samples) + extra * sum(terminated)


def test_extra_update_on_termination_needs_one_update_per_sample():
    from decomarl.config.validate import ConfigError, validate
    cfg = make_cfg("jad3", "pistonball_continuous", {**CONT, "extra_update_on_termination": True,
                                                      "updates_per_round": 5})
    with pytest.raises(ConfigError, match="extra_update_on_termination"):
        validate(dict(cfg))


@pytest.mark.parametrize("seeding", ["once", "each_episode"])
def test_train_seeding_each_episode_restarts_every_env_from_its_seed(seeding):
    """Parallel runner, 2 envs. Hopper's starts are continuous (reset noise), so equal first
    observations mean equal seeds: each_episode: every training episode of env i starts as a
    reset with seed + i; once: only the first does."""
    from decomarl.runners.make_env import make_env
    cfg = make_cfg("jad3", "gym_split", {"env_args.id": "Hopper-v5", "env_args.max_episode_steps": 20,
                                         "batch_size_run": 2, "seed": 11, "train_seeding": seeding,
                                         "obs_history": 0, "compile": False})
    r = runners.get("parallel")(cfg)
    r.setup(controllers.get(cfg.mac)(r.info, cfg))
    try:
        firsts = [np.asarray(r.run()[0].obs)[:2] for _ in range(3)]  # records are step-major: env 0, env 1
    finally:
        r.close()
    env = make_env(cfg)
    want = np.stack([env.reset(seed=11 + i)[0] for i in range(2)])
    env.close()
    np.testing.assert_array_equal(firsts[0], want)
    for later in firsts[1:]:
        assert np.array_equal(later, want) == (seeding == "each_episode")


@pytest.mark.parametrize("seeding", ["once", "each_episode"])
def test_train_seeding_in_the_episode_runner(seeding):
    cfg = make_cfg("qmix", "pistonball", {"env_args.n_pistons": 3, "env_args.max_cycles": 5, "seed": 7,
                                          "train_seeding": seeding})
    r = runners.get("episode")(cfg)
    r.setup(controllers.get(cfg.mac)(r.info, cfg))
    seen, real = [], r.env.reset
    r.env.reset = lambda seed=None: (seen.append(seed), real(seed=seed))[1]
    for _ in range(3):
        r.run()
    r.run(test_mode=True, env=r.test_env, seed=123)  # a test episode leaves the training seeds alone
    r.run()
    assert seen == ([7] * 4 if seeding == "each_episode" else [7, None, None, None])
