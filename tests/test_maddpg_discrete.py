"""Discrete MADDPG (``--config=maddpg_discrete``): the straight-through Gumbel-softmax, the critic's
TD(λ) target from the target actors' greedy actions and the target critic, the actor objective
(eq. 45), ε / Gumbel exploration and ``test_epsilon``, checkpoints and generators, a learning test on
5-piston Pistonball and runs through ``src/main.py`` in both exploration modes."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from decomarl.components.episode_buffer import EpisodeBatch
from decomarl.components.gumbel import gumbel_softmax, gumbel_softmax_st, sample_gumbel
from decomarl.envs.base import EnvInfo
from decomarl.learners.targets import masked_mse, td_lambda_target, td_target
from decomarl.training.checkpoint import generators

from conftest import assert_completed, fixed_policy_return, make_cfg, run_main, sacred_run_dirs, train_in_process

N_AGENTS, N_ACTIONS, OBS, STATE, T = 3, 3, 4, 5, 4
INFO = EnvInfo(N_AGENTS, OBS, STATE, T, "discrete", N_ACTIONS)


def _learner(**extra):
    from decomarl.registry import controllers, learners
    cfg = make_cfg("maddpg_discrete", overrides={"gamma": 0.9, "hidden_dim": 16, "critic_hidden_dim": 32,
                                                 "env_args.n_pistons": N_AGENTS, **extra})
    torch.manual_seed(0)
    mac = controllers.get(cfg.mac)(INFO, cfg)
    return learners.get(cfg.learner)(mac, INFO, cfg), cfg


def _batch() -> EpisodeBatch:
    """Episode 0: 4 steps, cut by the time limit. Episode 1: terminal at t=1, then padding.
    Episode 2: 3 steps, terminal at t=2. Some next actions are unavailable."""
    g = torch.Generator().manual_seed(0)
    B = 3
    avail = torch.ones(B, T + 1, N_AGENTS, N_ACTIONS)
    avail[0, 1, 0, 1:] = 0  # agent 0 may only take action 0 at t = 1 of episode 0
    avail[2, 2, 1, 0] = 0
    return EpisodeBatch(
        obs=torch.randn(B, T + 1, N_AGENTS, OBS, generator=g), state=torch.randn(B, T + 1, STATE, generator=g),
        avail_actions=avail, actions=torch.randint(0, N_ACTIONS, (B, T, N_AGENTS), generator=g),
        reward=torch.randn(B, T, generator=g) * 3,
        terminated=torch.tensor([[0.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]),
        truncated=torch.tensor([[0.0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]]),
        filled=torch.tensor([[1.0, 1, 1, 1], [1, 1, 0, 0], [1, 1, 1, 0]]))


def _perturb(module: torch.nn.Module, scale: float, seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in module.parameters():
            p.add_(scale * torch.randn(p.shape, generator=g))


# ------------------------------------------------------------------------------ Gumbel-softmax
@pytest.mark.parametrize("temperature", [0.5, 1.0, 3.0])
def test_straight_through_gumbel_is_one_hot_forward_and_softmax_backward(temperature):
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(6, 4, 5, generator=g, requires_grad=True)
    noise = sample_gumbel(logits.shape, g)
    y = gumbel_softmax_st(logits, temperature, noise)
    hard = F.one_hot((logits + noise).argmax(-1), 5).float()
    assert torch.equal(y, hard)  # exactly one-hot: values 0 and 1, one 1 per row, at argmax(logits + g)
    w = torch.randn(6, 4, 5, generator=g)
    (grad,) = torch.autograd.grad((w * y).sum(), logits)
    (expected,) = torch.autograd.grad((w * F.softmax((logits + noise) / temperature, -1)).sum(), logits)
    assert grad.abs().sum() > 0
    torch.testing.assert_close(grad, expected, rtol=0, atol=1e-7)


def test_gumbel_softmax_samples_softmax_and_never_an_unavailable_action():
    logits = torch.tensor([1.0, 0.0, -1.0, 2.0]).expand(20000, 4).clone().requires_grad_(True)
    avail = torch.tensor([1.0, 1.0, 1.0, 0.0]).expand(20000, 4)
    y = gumbel_softmax(logits, 1.0, torch.Generator().manual_seed(3), avail)
    assert y[:, 3].sum() == 0
    freq = y.detach().mean(0)
    torch.testing.assert_close(freq[:3], F.softmax(logits[0, :3], -1).detach(), atol=0.015, rtol=0)
    (grad,) = torch.autograd.grad((y * torch.arange(4.0)).sum(), logits)
    assert torch.isfinite(grad).all() and (grad[:, 3] == 0).all()
    again = gumbel_softmax(logits, 1.0, torch.Generator().manual_seed(3), avail)
    assert torch.equal(y, again)  # reproducible from the generator


# ------------------------------------------------------------------------------------ critic
def test_critic_target_uses_target_actors_greedy_actions_target_critic_and_td_lambda():
    learner, cfg = _learner(td_lambda=0.8)
    _perturb(learner.target_mac, 0.5, 1)
    _perturb(learner.target_critic, 0.5, 2)
    batch = _batch()

    def greedy(mac):  # per agent, by hand: the best available action's one-hot
        logits = mac.logits_sequence(batch)[:, 1:]
        avail = batch.avail_actions[:, 1:]
        out = torch.zeros_like(logits)
        for a in range(N_AGENTS):
            best = logits[..., a, :].masked_fill(avail[..., a, :] == 0, -1e30).argmax(-1)
            out[..., a, :] = F.one_hot(best, N_ACTIONS).float()
        return out

    with torch.no_grad():
        u_target, u_online = greedy(learner.target_mac), greedy(learner.mac)
        assert not torch.equal(u_target, u_online)  # the perturbation changed some greedy actions
        assert u_target[0, 0, 0, 0] == 1  # the only available action at t = 1 of episode 0
        v = learner.target_critic(batch.state[:, 1:], u_target.flatten(-2)).squeeze(-1)
        expected = td_lambda_target(batch.reward, batch.terminated, batch.filled, v, 0.9, 0.8)
        y = learner.critic_targets(batch)
        torch.testing.assert_close(y, expected)
        # neither the online actors nor the online critic would give the same target
        v_online_actors = learner.target_critic(batch.state[:, 1:], u_online.flatten(-2)).squeeze(-1)
        v_online_critic = learner.critic(batch.state[:, 1:], u_target.flatten(-2)).squeeze(-1)
        for wrong in (v_online_actors, v_online_critic):
            wrong_y = td_lambda_target(batch.reward, batch.terminated, batch.filled, wrong, 0.9, 0.8)
            assert not torch.allclose((y * batch.filled), (wrong_y * batch.filled))
        # a terminal step does not bootstrap; λ = 0 is the one-step target
        torch.testing.assert_close(y[1, 1], batch.reward[1, 1])
    learner0, _ = _learner(td_lambda=0.0)
    learner0.target_mac.load_state_dict(learner.target_mac.state_dict())
    learner0.target_critic.load_state_dict(learner.target_critic.state_dict())
    torch.testing.assert_close(learner0.critic_targets(batch), td_target(batch.reward, batch.terminated, v, 0.9))


def test_critic_loss_is_masked_mse_of_the_taken_one_hot_actions():
    learner, _ = _learner()
    batch = _batch()
    loss, q_taken, y = learner.critic_loss(batch)
    joint = torch.cat([F.one_hot(batch.actions[..., a], N_ACTIONS).float() for a in range(N_AGENTS)], -1)
    q = learner.critic(batch.state[:, :-1], joint).squeeze(-1)
    torch.testing.assert_close(q_taken, q)
    torch.testing.assert_close(loss, masked_mse(q, y, batch.filled))


# ------------------------------------------------------------------------------------- actor
def test_actor_loss_puts_each_agents_gumbel_action_among_the_others_buffer_actions():
    learner, cfg = _learner(gumbel_temperature=0.7)
    batch = _batch()
    state = learner.generator.get_state()
    loss, _ = learner.actor_loss(batch)
    # by hand: the same Gumbel noise, one agent at a time
    g = torch.Generator()
    g.set_state(state)
    logits = learner.mac.logits_sequence(batch)[:, :-1]
    masked = logits.masked_fill(batch.avail_actions[:, :-1] == 0, -1e10)
    pi = gumbel_softmax_st(masked, 0.7, sample_gumbel(logits.shape, g))
    u = F.one_hot(batch.actions, N_ACTIONS).float()
    total = 0.0
    for a in range(N_AGENTS):
        joint = torch.cat([pi[..., b, :] if b == a else u[..., b, :] for b in range(N_AGENTS)], -1)
        total = total + (learner.critic(batch.state[:, :-1], joint).squeeze(-1) * batch.filled).sum()
    expected = -total / (batch.filled.sum() * N_AGENTS)
    torch.testing.assert_close(loss, expected)


def test_actor_logit_penalty_adds_lambda_times_mean_square_logit_over_filled_steps():
    plain, _ = _learner()
    penalised, _ = _learner(actor_logit_reg=0.5)
    batch = _batch()
    penalised.generator.set_state(plain.generator.get_state())
    loss0, logits = plain.actor_loss(batch)
    loss1, _ = penalised.actor_loss(batch)
    m = batch.filled[..., None, None].expand_as(logits)
    torch.testing.assert_close(loss1 - loss0, 0.5 * (logits.pow(2) * m).sum() / m.sum())


def test_train_steps_actors_and_critic_and_moves_targets_softly():
    learner, _ = _learner(target_tau=0.1)
    batch = _batch()
    before = {k: {n: p.clone() for n, p in m.named_parameters()}
              for k, m in (("mac", learner.mac), ("critic", learner.critic), ("target_critic", learner.target_critic))}
    stats = learner.train(batch, 0)
    assert set(stats) >= {"critic_loss", "actor_loss", "critic_grad_norm", "actor_grad_norm", "q_taken_mean"}
    assert all(np.isfinite(v) for v in stats.values())
    for k, m in (("mac", learner.mac), ("critic", learner.critic)):
        assert any(not torch.equal(p, before[k][n]) for n, p in m.named_parameters()), k
    for n, p in learner.target_critic.named_parameters():  # target ← 0.9 target + 0.1 online
        torch.testing.assert_close(p, 0.9 * before["target_critic"][n] + 0.1 * dict(learner.critic.named_parameters())[n])
    assert all(p.requires_grad for p in learner.critic.parameters())


def test_training_draws_only_from_its_own_generators_and_checkpoints_round_trip():
    def one_update(global_seed: int):
        learner, _ = _learner()
        torch.manual_seed(global_seed)  # the global RNG must not matter once the networks exist
        learner.train(_batch(), 0)
        return learner
    a, b = one_update(1), one_update(2)
    for (n, p), q in zip(a.mac.named_parameters(), b.mac.parameters()):
        assert torch.equal(p, q), n
    assert {"1.generator", "0.generator"} <= set(generators(a.mac, a))
    c, _ = _learner(seed=5)
    c.load_state_dict(a.state_dict())
    for (n, p), q in zip(a.state_dict()["target_critic"].items(), c.state_dict()["target_critic"].values()):
        assert torch.equal(p, q), n
    assert c.n_updates == 1


# -------------------------------------------------------------------------------- exploration
def _controller(**extra):
    from decomarl.registry import controllers
    cfg = make_cfg("maddpg_discrete", overrides={"hidden_dim": 8, "env_args.n_pistons": 2, "epsilon_start": 1.0,
                                                 "epsilon_finish": 0.05, "epsilon_anneal_time": 1000, **extra})
    info = EnvInfo(2, OBS, STATE, T, "discrete", 2)
    mac = controllers.get(cfg.mac)(info, cfg)
    with torch.no_grad():  # constant logits (3, 0): action 0 greedy, softmax P(1) = 1 / (1 + e³)
        mac.agent.fc2.weight.zero_()
        mac.agent.fc2.bias.copy_(torch.tensor([3.0, 0.0]))
    return mac


def _p_action_1(mac, t_env: int, test_mode: bool, n: int = 20000) -> float:
    mac.init_hidden(n)
    actions = mac.select_actions(torch.randn(n, 2, OBS), torch.ones(n, 2, 2), t_env, test_mode)
    return actions.float().mean().item()


def test_epsilon_exploration_follows_the_linear_schedule_and_test_epsilon_only_in_tests():
    mac = _controller(exploration="epsilon", test_epsilon=0.3)
    for t, eps in ((0, 1.0), (500, 0.525), (1000, 0.05), (5000, 0.05)):
        assert mac.exploration(t)["epsilon"] == pytest.approx(eps)
        assert _p_action_1(mac, t, test_mode=False) == pytest.approx(eps / 2, abs=0.015)  # random half the time
        assert _p_action_1(mac, t, test_mode=True) == pytest.approx(0.3 / 2, abs=0.015)  # test_epsilon, any t
    assert _p_action_1(_controller(exploration="epsilon", test_epsilon=0.0), 0, test_mode=True) == 0.0  # greedy


def test_gumbel_exploration_samples_the_softmax_and_tests_are_greedy():
    mac = _controller(exploration="gumbel")
    p1 = 1 / (1 + np.exp(3.0))
    for t in (0, 100000):  # no schedule: Gumbel-max is a sample of softmax(logits) at every t
        assert _p_action_1(mac, t, test_mode=False) == pytest.approx(p1, abs=0.01)
    assert _p_action_1(mac, 0, test_mode=True) == 0.0
    assert mac.exploration(0) == {}
    assert _p_action_1(_controller(exploration="gumbel", test_epsilon=0.5), 0, test_mode=True) == pytest.approx(0.25, abs=0.015)


def test_unknown_exploration_mode_is_a_config_error():
    from decomarl.config.loader import ConfigError
    with pytest.raises(ConfigError, match="exploration"):
        make_cfg("maddpg_discrete", exploration="boltzmann")


# ------------------------------------------------------------------------------------ learning
N_PISTONS, NEAR_OPTIMAL_RETURN = 5, 97.0  # ≈ 97: the best greedy return measured on the 25 test seeds
TEST_SEEDS = range(1_000_000, 1_000_025)
# Short-budget settings (the thesis's 100k-step ones learn too slowly for a test): 4 updates per
# episode, critic 64 units, critic and actor clip 10 (0.5 barely moves a critic whose loss is
# ~250 in 3k steps) and a 0.01·E[logits²] actor penalty. Without the penalty the actors' logits
# saturate (spread ≈ 9) before the critic is any good, and on seed 1 the greedy policy ends "all
# down" (56.3): the thesis's own diagnosis of discrete MADDPG (§7.1.4). Measured greedy test
# returns with these settings, seeds 1 / 2 / 3: 92.3 / 92.3 / 85.5 (22-36 s each, 2 cores, load ≈ 5;
# without the penalty: 56.3 / 85.1 / 85.5).
LEARN = {"env_args.n_pistons": N_PISTONS, "t_max": 3000, "epsilon_anneal_time": 1500, "batch_size": 8,
         "updates_per_round": 4, "critic_hidden_dim": 64, "grad_norm_clip": 10.0, "actor_logit_reg": 0.01,
         "target_tau": 0.05, "test_interval": 3000, "log_interval": 3000, "save_model": False,
         "use_tensorboard": False, "use_tqdm": False, "seed": 1}


def _fixed_policy_return(policy, rollouts: int = 1) -> float:
    """Mean return of ``policy(rng) -> actions`` on the test seeds (5 pistons, -0.25 per step)."""
    return fixed_policy_return(policy, N_PISTONS, rollouts)



@pytest.mark.slow
def test_learns_on_small_pistonball_and_clearly_beats_a_random_policy():
    """3000 steps (ε 1 -> 0.05 over 1500, settings above): the greedy test return must pass
    halfway between a random policy (≈ 40, measured here) and ≈ 97. The pass mark (≈ 69) also
    rejects "all pistons down" (56.3), which an actor whose logits saturated early falls into."""
    random_return = _fixed_policy_return(lambda rng: rng.integers(0, 2, N_PISTONS), rollouts=2)
    all_down = _fixed_policy_return(lambda rng: np.zeros(N_PISTONS, int))
    threshold = (random_return + NEAR_OPTIMAL_RETURN) / 2
    assert 20 < random_return < 60 and all_down < threshold, (random_return, all_down)
    cfg = make_cfg("maddpg_discrete", overrides=LEARN)
    assert cfg.test_seed == TEST_SEEDS[0] and cfg.test_nepisode == len(TEST_SEEDS) and cfg.test_epsilon == 0
    result, logger = train_in_process(cfg)
    assert result["t_env"] >= LEARN["t_max"] and "critic_loss" in logger.recent  # it really trained
    learned = result["test_return_mean"]
    assert learned > threshold, f"greedy test return {learned:.1f} <= {threshold:.1f} (random {random_return:.1f})"


# ------------------------------------------------------------------------------- src/main.py
@pytest.mark.slow
@pytest.mark.parametrize("exploration", ["gumbel", "epsilon"])
def test_main_runs_both_exploration_modes(exploration, tmp_path):
    results = tmp_path / "res"
    proc = run_main(["--config=maddpg_discrete", "--env-config=pistonball", "with", f"local_results_path={results}",
                     f"exploration={exploration}", "test_epsilon=0.05", "t_max=300", "env_args.n_pistons=3",
                     "batch_size=2", "test_nepisode=2", "test_interval=300", "log_interval=150",
                     "use_tensorboard=False", "use_tqdm=False", "seed=1"], cwd=str(tmp_path))
    runs = sacred_run_dirs(str(results))
    assert len(runs) == 1, proc.stderr[-3000:]
    assert_completed(proc, runs[0])
    from conftest import read_metrics
    metrics = read_metrics(runs[0])
    assert "critic_loss" in metrics and "test_return_mean" in metrics
    assert ("epsilon" in metrics) == (exploration == "epsilon")
