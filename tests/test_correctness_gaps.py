"""Pieces that had no test: the running reward statistics and reward standardisation (scale,
not shift, unless asked), JAD3's actor stats under a policy delay and how a log window averages
stats that not every update has, and MaMuJoCo's one-line errors (no library banner before them)."""
from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from decomarl.components.episode_buffer import EpisodeBatch
from decomarl.envs.base import EnvInfo
from decomarl.learners import q_learner as q_learner_module
from decomarl.records.logging import mean_stats
from decomarl.utils.running_stats import RunningMeanStd

from conftest import make_cfg, run_main
from test_continuous_maths import build, make_batch


# ================================================================= RunningMeanStd
# uneven batch sizes (one of them empty), from distributions with different means and spreads
BATCHES = [(1, 3.0, 0.1), (7, -2.0, 1.0), (64, 0.5, 4.0), (0, 0.0, 1.0), (3, 10.0, 0.5), (250, -1.0, 2.0)]


def _batches(shape: tuple[int, ...] = ()) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return [loc + scale * torch.randn(n, *shape, generator=g, dtype=torch.float64) for n, loc, scale in BATCHES]


@pytest.mark.parametrize("shape", [(), (3,)], ids=["scalar", "vector"])
def test_running_mean_std_matches_numpy_after_every_update(shape):
    exact = RunningMeanStd(shape, epsilon=0.0)  # no prior: the statistics of the data alone
    prior = RunningMeanStd(shape)  # the default: a prior of weight 1e-4 at mean 0, var 1
    seen: list[np.ndarray] = []
    for x in _batches(shape):
        exact.update(x)
        prior.update(x)
        seen.append(x.numpy())
        data = np.concatenate(seen)
        if len(data) == 0:
            continue
        np.testing.assert_allclose(exact.mean.numpy(), data.mean(0), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(exact.var.numpy(), data.var(0), rtol=1e-10, atol=1e-12)  # population var
        assert exact.count == len(data)
        # the prior's weight 1e-4 at var 1 (and (mean − 0)²) shows only in the first sample's var
        np.testing.assert_allclose(prior.mean.numpy(), data.mean(0), rtol=1e-3, atol=1e-3)
        np.testing.assert_allclose(prior.var.numpy(), data.var(0), rtol=1e-3, atol=1e-2)
    assert exact.mean.shape == shape and exact.var.shape == shape
    # float32 input of any shape is flattened to samples of ``shape``
    flat = RunningMeanStd(shape, epsilon=0.0)
    flat.update(torch.cat(_batches(shape)).float().reshape(-1, 5, *shape))
    np.testing.assert_allclose(flat.mean.numpy(), data.mean(0), rtol=1e-5, atol=1e-5)


def test_running_mean_std_state_dict_round_trip():
    stats = RunningMeanStd()
    first, second = _batches()[:3], _batches()[3:]
    for x in first:
        stats.update(x)
    buf = io.BytesIO()
    torch.save(stats.state_dict(), buf)  # as a checkpoint holds it
    buf.seek(0)
    restored = RunningMeanStd()
    restored.load_state_dict(torch.load(buf))
    assert torch.equal(restored.mean, stats.mean) and torch.equal(restored.var, stats.var)
    assert restored.count == stats.count
    for x in second:  # and both go on identically
        stats.update(x)
        restored.update(x)
    assert torch.equal(restored.mean, stats.mean) and torch.equal(restored.var, stats.var)
    assert restored.count == stats.count
    assert not torch.equal(restored.mean, RunningMeanStd().mean)  # it really moved


# ================================================================= reward standardisation
def test_standardise_scales_by_the_running_std_and_shifts_only_when_asked():
    stats = RunningMeanStd(epsilon=0.0)
    stats.update(torch.tensor([1.0, 3.0, 5.0, 7.0]))  # mean 4, population std √5
    r = torch.tensor([[-1.0, 0.0, 2.0]])
    torch.testing.assert_close(stats.standardise(r), r / 5 ** 0.5)
    torch.testing.assert_close(stats.standardise(r, shift=True), (r - 4.0) / 5 ** 0.5)
    assert stats.standardise(r).dtype == torch.float32
    # a zero spread does not divide by zero
    flat = RunningMeanStd(epsilon=0.0)
    flat.update(torch.full((4,), 2.0))
    assert torch.isfinite(flat.standardise(r)).all()


def _discounted_return(rewards: torch.Tensor, gamma: float) -> float:
    return float((rewards * gamma ** torch.arange(len(rewards), dtype=rewards.dtype)).sum())


def test_subtracting_the_mean_can_flip_the_greedy_choice_scaling_cannot():
    """Pistonball-like rewards: progress of the ball minus 0.25 per step; the episode ends when
    the ball reaches the wall. From the start state the agents can push the ball to the wall at
    once ("fast", 2 steps) or let it lie for 4 steps first ("slow", 6 steps): the same progress,
    so "fast" is better by the 4 time penalties. The replay data also holds failed episodes in
    which the ball rolled back, so the running mean reward is below −0.25: subtracting it adds
    more than 0.25 per step, and the longer episode now has the larger return."""
    gamma = 0.99
    fast = torch.tensor([0.75, 0.75])                          # progress 1 per step − 0.25
    slow = torch.tensor([-0.25] * 4 + [0.75] * 2)              # waits 4 steps, then the same progress
    failed = torch.full((10,), -0.75)                          # time limit, ball rolling back
    stats = RunningMeanStd()
    stats.update(torch.cat([fast, slow, failed]))
    assert stats.mean.item() < -0.25

    def greedy(transform) -> str:  # argmax of Q(s0, fast), Q(s0, slow): their discounted returns
        q = {name: _discounted_return(transform(r), gamma) for name, r in (("fast", fast), ("slow", slow))}
        return max(q, key=q.get)

    assert greedy(lambda r: r) == "fast"
    assert greedy(stats.standardise) == "fast"  # scaling by 1/σ > 0 keeps every return's order
    assert greedy(lambda r: stats.standardise(r, shift=True)) == "slow"  # shifting flips it


N, A, T = 2, 3, 3
INFO = EnvInfo(N, 4, 2, T, "discrete", A)


def _episodes() -> EpisodeBatch:
    """Episode 0: three steps; episode 1: terminal at t = 1, then one padded step."""
    g = torch.Generator().manual_seed(0)
    return EpisodeBatch(
        obs=torch.randn(2, T + 1, N, 4, generator=g), state=torch.randn(2, T + 1, 2, generator=g),
        avail_actions=torch.ones(2, T + 1, N, A), actions=torch.randint(0, A, (2, T, N), generator=g),
        reward=torch.tensor([[1.0, -0.5, 2.0], [0.5, 3.0, 100.0]]),  # 100: padding, never counted
        terminated=torch.tensor([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
        truncated=torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]),
        filled=torch.tensor([[1.0, 1.0, 1.0], [1.0, 1.0, 0.0]]))


@pytest.mark.parametrize("shift", [False, True], ids=["scale", "scale_and_shift"])
@pytest.mark.parametrize("alg", ["qmix", "iql"])
def test_q_learner_standardises_rewards_by_the_running_std(alg, shift, monkeypatch):
    from decomarl.registry import controllers, learners
    cfg = make_cfg(alg, overrides={"standardise_rewards": True, "standardise_rewards_shift": shift,
                                   "hidden_dim": 8, "env_args.n_pistons": N})
    torch.manual_seed(0)
    learner = learners.get(cfg.learner)(controllers.get(cfg.mac)(INFO, cfg), INFO, cfg)
    seen = []
    real = q_learner_module.td_target

    def spy(reward, terminated, next_value, gamma):
        seen.append(reward.detach().clone())
        return real(reward, terminated, next_value, gamma)

    monkeypatch.setattr(q_learner_module, "td_target", spy)
    batch = _episodes()
    learner.train(batch, 0)
    learner.train(batch, 0)  # the statistics gather over updates: 10 real rewards after two

    real_r = batch.reward[batch.filled.bool()].numpy()  # the 5 real rewards of one batch
    mean, std = real_r.mean(), real_r.std()
    assert mean > 0.5  # a shift would show
    r = seen[-1] if alg == "qmix" else seen[-1].squeeze(-1)
    expected = (batch.reward - (mean if shift else 0.0)) / std
    m = batch.filled.bool()
    torch.testing.assert_close(r[m], expected[m], rtol=1e-3, atol=1e-3)
    # and the statistics saw the real steps only (the padded 100 is not in them)
    assert learner.reward_stats.mean.item() == pytest.approx(mean, rel=1e-3)
    assert learner.reward_stats.var.item() == pytest.approx(std ** 2, rel=1e-3)


# ================================================================= stats of a log window
def test_mean_stats_averages_each_key_over_the_dicts_that_have_it():
    stats = [{"critic_loss": 1.0}, {"critic_loss": 3.0, "actor_loss": 10.0},
             {"critic_loss": 5.0}, {"critic_loss": 7.0, "actor_loss": 20.0, "extra": -1.0}]
    out = mean_stats(stats)
    assert out == {"critic_loss": 4.0, "actor_loss": 15.0, "extra": -1.0}
    assert list(out) == ["critic_loss", "actor_loss", "extra"]  # first-seen order
    assert mean_stats([]) == {}
    assert mean_stats([{}, {"a": 2.0}]) == {"a": 2.0}


def test_jad3_logs_actor_stats_of_actor_steps_only():
    """policy_delay 2, 4 updates: the actor steps at updates 2 and 4. Only those return actor
    stats, so the window's actor_loss is the mean over the two actor steps."""
    cfg, mac, learner = build("jad3", {"policy_delay": 2, "policy_delay_first": False, "actor_hidden_dim": 16, "critic_hidden_dim": 16})
    actor_losses = []
    policy_loss = learner.policy_loss

    def recording_policy_loss(batch):
        loss, z = policy_loss(batch)
        actor_losses.append(loss.item())
        return loss, z

    learner.policy_loss = recording_policy_loss
    stats = [learner.train(make_batch(seed=k), t_env=10 * k) for k in range(1, 5)]

    assert len(actor_losses) == 2
    for k, s in enumerate(stats, 1):
        has = {key in s for key in ("actor_loss", "actor_grad_norm", "actor_saturated")}
        assert has == {k % 2 == 0}, f"update {k}: {sorted(s)}"
    assert [stats[1]["actor_loss"], stats[3]["actor_loss"]] == pytest.approx(actor_losses)
    window = mean_stats(stats)
    assert window["actor_loss"] == pytest.approx(np.mean(actor_losses))
    assert window["critic_loss"] == pytest.approx(np.mean([s["critic_loss"] for s in stats]))
    # the first window of a run (first dict without actor stats) still has them
    assert "actor_loss" in mean_stats(stats[:2])
    # a learner restored from the checkpoint after update 4 returns the same stats as the
    # uninterrupted one: at update 5 no actor stats, at update 6 the actor step's
    restored = build("jad3", {"policy_delay": 2, "policy_delay_first": False, "actor_hidden_dim": 16, "critic_hidden_dim": 16})[2]
    buf = io.BytesIO()
    torch.save(learner.state_dict(), buf)  # through bytes, as a checkpoint: an in-memory state_dict
    buf.seek(0)                            # would share the optimiser's moment tensors
    restored.load_state_dict(torch.load(buf))
    restored.generator.set_state(learner.generator.get_state())
    for k in (5, 6):
        a, b = learner.train(make_batch(seed=k), 10 * k), restored.train(make_batch(seed=k), 10 * k)
        assert sorted(a) == sorted(b), f"update {k}: {sorted(a)} vs restored {sorted(b)}"
        assert ("actor_loss" in a) == (k % 2 == 0)
        assert a == pytest.approx(b, rel=1e-5)


# ================================================================= MaMuJoCo errors
def test_mamujoco_config_error_is_one_line_on_stderr(tmp_path):
    """A bad MaMuJoCo setting fails at env construction with one ``decomarl: error:`` line:
    no Gymnasium-Robotics notice printed before it when the adapter imports the library."""
    pytest.importorskip("gymnasium_robotics")
    proc = run_main(["--config=jad3", "--env-config=swimmer", "with", "env_args.agent_conf=bogus"], str(tmp_path),
                    timeout=300)
    assert proc.returncode != 0
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("decomarl: error: env_args.agent_conf"), lines[0]


def test_parallel_runner_test_mode_is_greedy_and_counts_nothing():
    """``run(test_mode=True)`` on the training envs: π(o) without noise, no transitions, no steps counted."""
    import torch
    from decomarl.registry import controllers, runners

    cfg = make_cfg("jad3", "pistonball_continuous", {"env_args.n_pistons": 3, "test_nepisode": 1, "sigma_start": 5.0})
    runner = runners.get(cfg.runner)(cfg)
    mac = controllers.get(cfg.mac)(runner.info, cfg)
    runner.setup(mac)
    seen = []
    real = mac.select_actions
    mac.select_actions = lambda obs, avail, t, test_mode: seen.append(test_mode) or real(obs, avail, t, test_mode)
    try:
        chunk, returns = runner.run(test_mode=True)
        assert chunk is None and len(returns) == 1 and runner.t_env == 0 and runner.episodes == 0
        assert seen and all(seen)
        g = mac.generator.get_state()
        runner.run(test_mode=True)
        assert torch.equal(g, mac.generator.get_state())  # no exploration noise drawn
        chunk, _ = runner.run(test_mode=False)
        assert chunk.n_samples == runner.t_env > 0 and not all(seen[-chunk.n_samples:])
    finally:
        runner.close()


def test_single_agent_view_groups_are_checked_against_one_agent():
    """TD3 sees one agent: per-agent groups of the multi-agent env do not apply to it."""
    from decomarl.config.loader import ConfigError, build_config
    from decomarl.config.validate import validate

    validate(build_config("td3", "pistonball_continuous", {"env_args.n_pistons": 4, "actor_groups": [[0]]}), "td3")
    with pytest.raises(ConfigError, match=r"^actor_groups: "):
        validate(build_config("td3", "pistonball_continuous", {"env_args.n_pistons": 4,
                                                               "actor_groups": [[0, 1], [2, 3]]}), "td3")
