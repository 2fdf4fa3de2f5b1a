"""Maths of the continuous actor-critic methods on hand-made tensors and tiny networks.

JAD3's clipped double-Q target over the *mixed* values, target-policy smoothing (noise and Box
clips, σ_target schedule), delayed actor/target updates, the actor objectives (min over the two
approximations of Q_a or Q_tot, or approximation 1 only), actor steps that leave critics and
mixers alone, actor gradients that reach every agent's weights, MADDPG's buffer actions for the
other agents, critic targets taken from the target networks (perturbed so they differ from the
online ones), bootstrapping through time-limit cuts (learner and runner), Gaussian exploration
and start_steps, AgentCritic copies / grouped forwards against per-agent references,
ObsHistory features and the SingleAgentView.
"""
from __future__ import annotations


import numpy as np
import pytest
import torch
import torch.nn as nn
import torch.nn.functional as F

from decomarl.components.obs_history import ObsHistory, feature_dim
from decomarl.components.transition_buffer import TransitionBatch
from decomarl.envs.base import EnvInfo, MultiAgentEnv
from decomarl.envs.single_agent_view import SingleAgentView
from decomarl.learners import jad3 as jad3_module
from decomarl.learners import maddpg as maddpg_module
from decomarl.modules.actors.mlp_actor import MLPActor
from decomarl.modules.critics.agent_critic import AgentCritic
from decomarl.modules.mixers.qmix import QMixer
from decomarl.modules.grouping import AgentGroups
from decomarl.registry import controllers, learners, runners

from conftest import QUIET, make_cfg

# 3 continuous agents in [-1, 1], the shapes of continuous Pistonball with 3 pistons
INFO3 = EnvInfo(3, 4, 3, 125, "continuous", 1, (-1.0,), (1.0,))
GROUPS = {"shared": "shared", "individual": "individual", "two_groups": [[0, 2], [1]]}


def build(alg: str, overrides: dict | None = None, info: EnvInfo = INFO3, seed: int = 0):
    """(cfg, mac, learner) on hand-made env facts; no env is built."""
    # n_pistons only has to pass the env's check (>= 2); the learner sees ``info``'s agent count
    cfg = make_cfg(alg, "pistonball_continuous", {"env_args.n_pistons": max(info.n_agents, 2), "seed": seed,
                                                  **(overrides or {})})
    torch.manual_seed(seed)
    mac = controllers.get(cfg.mac)(info, cfg)
    learner = learners.get(cfg.learner)(mac, info, cfg)
    return cfg, mac, learner


def make_batch(info: EnvInfo = INFO3, B: int = 16, seed: int = 0, feat: int | None = None) -> TransitionBatch:
    g = torch.Generator().manual_seed(seed)
    N, A, S, Fd = info.n_agents, info.n_actions, info.state_shape, feat or info.obs_shape
    return TransitionBatch(
        obs=torch.randn(B, N, Fd, generator=g), state=torch.randn(B, S, generator=g),
        actions=torch.rand(B, N, A, generator=g) * 2 - 1, reward=torch.randn(B, generator=g),
        terminated=(torch.rand(B, generator=g) < 0.4).float(),
        next_obs=torch.randn(B, N, Fd, generator=g), next_state=torch.randn(B, S, generator=g))


def flat_state(learner) -> list[torch.Tensor]:
    """Copies of an actor-critic learner's four flat weight buffers (actor, critic, their targets)."""
    return [w.flat.detach().clone() for w in (learner.actor_weights, learner.critic_weights,
                                               learner.target_actor_weights, learner.target_critic_weights)]


def snapshot(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def same(module, snap) -> bool:
    return all(torch.equal(p, s) for p, s in zip(module.parameters(), snap))


def perturb(*modules, scale: float = 0.3, seed: int = 321) -> None:
    """Add N(0, scale²) noise to every parameter of ``modules`` (``None`` skipped): a target
    network then differs from the online one it was copied from, so a learner that bootstraps
    from the wrong one gives a different target. (The flat-buffer views are updated in place.)"""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in modules:
            for p in (m.parameters() if m is not None else ()):
                p.add_(scale * torch.randn(p.shape, generator=g))


class TableCritic(nn.Module):
    """Q_a of both approximations = ``table (B, 2, N)`` + ``coef (2, N)`` · u_a; records its inputs."""

    def __init__(self, table: torch.Tensor, coef: torch.Tensor | None = None) -> None:
        super().__init__()
        self.table, self.coef = table, coef if coef is not None else torch.zeros(table.shape[1:])
        self.calls: list[tuple[torch.Tensor, torch.Tensor]] = []

    def forward(self, obs, actions, copies=None):
        self.calls.append((obs.detach().clone(), actions.detach().clone()))
        q = self.table + self.coef * actions[..., 0].unsqueeze(-2)
        return q if copies is None else q[:, :copies]


class WeightedSumMixer(nn.Module):
    """Q_tot_k = Σ_a w_ka Q_ka for each approximation k (a known, linear batched 'mixer');
    ``(B, K, N)`` -> ``(B, K)`` like the learners' mixers; records the states it is given."""

    def __init__(self, *w: torch.Tensor) -> None:
        super().__init__()
        self.w = torch.stack(w)  # (K, N)
        self.states: list[torch.Tensor] = []

    def forward(self, q, state):
        self.states.append(state.detach().clone())
        return (q * self.w).sum(-1)


def capture_policy_output(mac, monkeypatch):
    """Record π(o) of every ``mac.policy`` call (the actor objectives' policy actions) and the
    gradient the actor loss sends it."""
    outs: list[torch.Tensor] = []
    grads: list[torch.Tensor] = []
    orig = mac.policy

    def policy(obs):
        out, z = orig(obs)
        outs.append(out)
        out.register_hook(lambda g: grads.append(g.clone()))
        return out, z

    monkeypatch.setattr(mac, "policy", policy)
    return outs, grads


# ================================================================= JAD3 / TD3 critic target (eq. 53)
@pytest.mark.parametrize("mixer", ["qmix", ""], ids=["mixed", "no_mixer"])
def test_jad3_target_is_min_over_the_two_mixed_target_values(mixer):
    B, N = 64, 3
    cfg, mac, learner = build("jad3", {"mixer": mixer, "target_sigma_start": 0.0, "target_sigma_finish": 0.0})
    perturb(learner.target_mac)  # θ_targ ≠ θ, so an online actor in the target would show
    batch = make_batch(B=B, seed=1)
    g = torch.Generator().manual_seed(2)
    table = 3 * torch.randn(B, 2, N, generator=g)
    w1, w2 = torch.tensor([1.0, 2.0, 0.5]), torch.tensor([0.3, 1.0, 3.0])
    learner.target_critic = TableCritic(table)
    if mixer:
        learner.target_mixer = WeightedSumMixer(w1, w2)

    y = learner.critic_target(batch, learner.target_noise(batch, 0))

    r, nt, gamma = batch.reward, 1 - batch.terminated, cfg.gamma
    if mixer:
        q_tot = torch.stack([(table[:, 0] * w1).sum(-1), (table[:, 1] * w2).sum(-1)], dim=1)  # (B, 2)
        expected = r + gamma * nt * q_tot.min(dim=1).values
        # what a wrong order would give: the per-agent min, then mixed (with either mixer)
        wrong = [r + gamma * nt * (table.min(dim=1).values * w).sum(-1) for w in (w1, w2)]
        wrong += [r + gamma * nt * q_tot[:, k] for k in (0, 1)] + [r + gamma * nt * q_tot.mean(1)]
        assert y.shape == (B,)
        # the mixers saw the next state
        torch.testing.assert_close(learner.target_mixer.states[-1], batch.next_state)
    else:
        expected = r[:, None] + gamma * nt[:, None] * table.min(dim=1).values  # y_a per agent
        wrong = [r[:, None] + gamma * nt[:, None] * table[:, k] for k in (0, 1)]
        assert y.shape == (B, N)
    torch.testing.assert_close(y, expected)
    for w in wrong:
        assert not torch.allclose(y, w, atol=1e-3)
    # the target critic was given o' and π_targ(o') (σ_target = 0: no smoothing noise)
    obs_in, act_in = learner.target_critic.calls[-1]
    torch.testing.assert_close(obs_in, batch.next_obs)
    with torch.no_grad():
        torch.testing.assert_close(act_in, learner.target_mac(batch.next_obs))
        assert not torch.allclose(act_in, mac(batch.next_obs), atol=1e-3)  # not π(o'; θ)
    # a terminal transition's target is its reward alone
    term = batch.terminated.bool()
    assert term.any() and (~term).any()
    torch.testing.assert_close(y[term], (r[:, None].expand_as(y) if not mixer else r)[term])


@pytest.mark.parametrize("clip", [0.05, 0.3, 1.0])
def test_target_policy_noise_is_clipped_to_c(clip):
    g = torch.Generator().manual_seed(0)
    xi = jad3_module.target_policy_noise(torch.zeros(20000, 3, 1), sigma=1e6, clip=clip, generator=g)
    assert xi.shape == (20000, 3, 1)
    assert (xi.abs() <= torch.tensor(clip)).all()  # c in float32, the noise's dtype
    # with a huge σ nearly every draw sits on a bound, both signs
    assert (xi == clip).float().mean() > 0.45 and (xi == -clip).float().mean() > 0.45
    # with a small σ nothing is clipped: N(0, σ)
    xi = jad3_module.target_policy_noise(torch.zeros(20000, 3, 1), sigma=0.01, clip=clip, generator=g)
    assert xi.std().item() == pytest.approx(0.01, rel=0.05)
    assert xi.mean().abs().item() < 0.001


def test_target_actions_are_clipped_to_the_box_and_smoothed_within_c():
    B = 2000
    batch = make_batch(B=B, seed=3)
    # huge σ, c = 10: every noisy target action leaves the Box, the clip brings it back to a bound
    cfg, mac, learner = build("jad3", {"target_sigma_start": 1e4, "target_sigma_finish": 1e4,
                                       "target_noise_clip": 10.0})
    learner.target_critic = TableCritic(torch.zeros(B, 2, 3))
    learner.critic_target(batch, learner.target_noise(batch, 0))
    _, a = learner.target_critic.calls[-1]
    assert a.min().item() >= -1.0 and a.max().item() <= 1.0
    assert (a == 1.0).float().mean() > 0.45 and (a == -1.0).float().mean() > 0.45
    # huge σ, small c: within c of π_targ (then Box-clipped), and not π_targ itself
    cfg, mac, learner = build("jad3", {"target_sigma_start": 1e4, "target_sigma_finish": 1e4,
                                       "target_noise_clip": 0.05})
    learner.target_critic = TableCritic(torch.zeros(B, 2, 3))
    learner.critic_target(batch, learner.target_noise(batch, 0))
    _, a = learner.target_critic.calls[-1]
    with torch.no_grad():
        pi = learner.target_mac(batch.next_obs)
    lo, hi = (pi - 0.05).clamp(-1, 1), (pi + 0.05).clamp(-1, 1)
    assert (a >= lo - 1e-6).all() and (a <= hi + 1e-6).all()
    assert ((a - pi).abs() > 0.04).float().mean() > 0.9


@pytest.mark.parametrize("anneal", [0, 400])
def test_target_sigma_decays_linearly_start_to_finish(anneal):
    t_max = 1000
    steps = anneal or t_max  # 0: over the whole run
    cfg, mac, learner = build("jad3", {"target_sigma_start": 0.3, "target_sigma_finish": 0.05, "t_max": t_max,
                                       "sigma_anneal_time": anneal, "sigma_schedule": "zero"})
    for t, frac in [(0, 0.0), (steps // 4, 0.25), (steps // 2, 0.5), (steps, 1.0), (5 * steps, 1.0)]:
        assert learner.target_sigma(t) == pytest.approx(0.3 + frac * (0.05 - 0.3))
    # the noise the target uses has that σ: π_targ ≡ 0, c large, std of the target actions ≈ σ_t
    B = 4000
    batch = make_batch(B=B, seed=4)
    learner.target_critic = TableCritic(torch.zeros(B, 2, 3))
    learner.target_mac = lambda obs: torch.zeros(*obs.shape[:-1], 1)
    for t in (0, steps // 2, steps):
        learner.critic_target(batch, learner.target_noise(batch, t))
        _, a = learner.target_critic.calls[-1]
        assert a.std().item() == pytest.approx(learner.target_sigma(t), rel=0.05)
    cfg, mac, learner = build("jad3", {"target_sigma_start": 0.3, "target_sigma_finish": 0.05, "t_max": t_max,
                                       "sigma_anneal_time": anneal, "sigma_schedule": "zero"})
    assert learner.train(make_batch(seed=5), steps // 2)["target_sigma"] == pytest.approx(0.175)


def test_target_sigma_counted_in_critic_updates():
    """target_sigma_clock: critic_updates: σ_target(k), k = critic updates done before this one,
    linear over target_sigma_anneal_time updates from 0, whatever the env step count."""
    cfg, mac, learner = build("jad3", {"target_sigma_start": 0.25, "target_sigma_finish": 0.05, "t_max": 1000,
                                       "target_sigma_clock": "critic_updates", "target_sigma_anneal_time": 4})
    seen = [learner.train(make_batch(seed=k), 10_000)["target_sigma"] for k in range(6)]
    assert seen == pytest.approx([0.25, 0.20, 0.15, 0.10, 0.05, 0.05])
    # the noise drawn has that σ: π_targ ≡ 0, c large, std of the target actions ≈ σ_target(k)
    B = 4000
    cfg, mac, learner = build("jad3", {"target_sigma_start": 0.25, "target_sigma_finish": 0.05, "t_max": 1000,
                                       "target_sigma_clock": "critic_updates", "target_sigma_anneal_time": 4,
                                       "target_noise_clip": 10.0})
    learner.n_critic_updates = 2
    batch = make_batch(B=B, seed=4)
    learner.target_critic = TableCritic(torch.zeros(B, 2, 3))
    learner.target_mac = lambda obs: torch.zeros(*obs.shape[:-1], 1)
    learner.critic_target(batch, learner.target_noise(batch, 0))
    assert learner.target_critic.calls[-1][1].std().item() == pytest.approx(0.15, rel=0.05)


# ================================================================= delayed actor and target updates
@pytest.mark.parametrize("alg, delay", [("jad3", 1), ("jad3", 3), ("td3", 2)])
def test_actor_and_targets_step_every_policy_delay_critic_updates(alg, delay):
    info = INFO3 if alg == "jad3" else EnvInfo(1, 3, 3, 10, "continuous", 3, (-1.0,) * 3, (1.0,) * 3)
    cfg, mac, learner = build(alg, {"policy_delay": delay, "policy_delay_first": False, "actor_hidden_dim": 16, "critic_hidden_dim": 16},
                              info=info)
    targets = [learner.target_mac, learner.target_critic] + ([learner.target_mixer] if learner.mixer else [])
    n = 3 * delay + 1
    for k in range(1, n + 1):
        before_actor, before_critic = snapshot(mac), snapshot(learner.critic)
        before_mix = snapshot(learner.mixer) if learner.mixer else []
        before_targets = [snapshot(t) for t in targets]
        stats = learner.train(make_batch(info, seed=k), t_env=10 * k)
        due = k % delay == 0
        assert not same(learner.critic, before_critic), f"update {k}: critic did not step"
        if learner.mixer:
            assert not same(learner.mixer, before_mix), f"update {k}: mixer did not step"
        assert same(mac, before_actor) != due, f"update {k}: actor {'not ' * due}stepped (delay {delay})"
        for t, b in zip(targets, before_targets):
            assert same(t, b) != due, f"update {k}: target {type(t).__name__} {'not ' * due}updated"
        assert ("actor_loss" in stats) == due  # actor stats from actor steps only
    assert learner.n_critic_updates == n


# ================================================================= actor objective (eq. 54)
@pytest.mark.parametrize("actor_min", [True, False], ids=["min", "q1"])
@pytest.mark.parametrize("actor_update", ["individual", "joint"])
def test_actor_objective_uses_min_over_approximations(actor_update, actor_min):
    B, N = 32, 3
    cfg, mac, learner = build("jad3", {"actor_update": actor_update, "actor_min": actor_min})
    batch = make_batch(B=B, seed=5)
    g = torch.Generator().manual_seed(6)
    table, coef = 2 * torch.randn(B, 2, N, generator=g), torch.randn(2, N, generator=g)
    w1, w2 = torch.tensor([1.0, 0.2, 2.0]), torch.tensor([0.5, 3.0, 1.0])
    learner.critic = TableCritic(table, coef)
    learner.mixer = WeightedSumMixer(w1, w2)

    obj, z = learner.actor_objective(batch)

    with torch.no_grad():
        pi = mac(batch.obs)[..., 0]  # (B, N)
    q = table + coef * pi.unsqueeze(1)  # (B, 2, N)
    if actor_update == "individual":
        options = {"min": q.min(dim=1).values, "q1": q[:, 0], "q2": q[:, 1], "mean": q.mean(1)}
    else:
        q_tot = torch.stack([(q[:, 0] * w1).sum(-1), (q[:, 1] * w2).sum(-1)], 1)  # (B, 2)
        options = {"min": q_tot.min(dim=1).values, "q1": q_tot[:, 0], "q2": q_tot[:, 1], "mean": q_tot.mean(1),
                   "mixed_min_q": (q.min(dim=1).values * w1).sum(-1)}
    want = "min" if actor_min else "q1"
    torch.testing.assert_close(obj.detach(), options[want])
    for name, other in options.items():
        if name != want:
            assert not torch.allclose(obj.detach(), other, atol=1e-3), f"objective also equals {name}"
    # the policy actions were given to the critic, with the current observations
    obs_in, act_in = learner.critic.calls[-1]
    torch.testing.assert_close(obs_in, batch.obs)
    torch.testing.assert_close(act_in[..., 0], pi)


@pytest.mark.parametrize("groups", ["shared", "individual", [[0], [1, 2]]], ids=["shared", "individual", "uneven"])
def test_critic_first_approximation_alone_equals_it_in_the_full_forward(groups):
    """``copies=1`` (the TD3-style actor objective reads Q_1 alone) computes exactly the first
    approximation of the full forward, values and the gradient it sends the actions."""
    torch.manual_seed(0)
    critic = AgentCritic(5, 2, AgentGroups(groups, 3), hidden_dim=8, copies=2)
    obs, u = torch.randn(16, 3, 5), torch.randn(16, 3, 2, requires_grad=True)
    full = critic(obs, u)
    (g_full,) = torch.autograd.grad(full[:, 0].sum(), u)
    first = critic(obs, u, copies=1)
    (g_first,) = torch.autograd.grad(first[:, 0].sum(), u)
    assert first.shape == (16, 1, 3)
    assert torch.equal(first[:, 0], full[:, 0]) and torch.equal(g_first, g_full)


@pytest.mark.parametrize("copies, layers", [(1, 1), (2, 2)])
def test_qmix_hypernetworks_in_one_product_equal_each_network_alone(copies, layers):
    """The four hypernetworks' first layers run as one product: W1, W2, b1, b2 equal each
    ``_Hypernet`` run alone on the states (float64)."""
    torch.manual_seed(0)
    mixer = QMixer(4, 6, mixing_embed_dim=8, hypernet_layers=layers, hypernet_embed=16, copies=copies).double()
    s = torch.randn(copies, 10, 6, dtype=torch.float64)
    got = mixer.hypernetworks(s)
    want = [mixer.hyper_w1(s), mixer.hyper_w2(s), mixer.hyper_b1(s), mixer.hyper_b2(s)]
    for g, w in zip(got, want):
        torch.testing.assert_close(g, w, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("actor_update", ["individual", "joint"])
def test_actor_step_changes_no_critic_or_mixer_weight(actor_update):
    cfg, mac, learner = build("jad3", {"actor_update": actor_update})
    batch = make_batch(seed=7)
    learner.train(make_batch(seed=8), 0)  # critics now have grads and optimiser state
    nets = [learner.critic, learner.mixer, learner.target_critic, learner.target_mixer]
    before = [snapshot(m) for m in nets]
    grads = [p.grad.clone() for p in learner.critic_params]
    actor_before = snapshot(mac)

    learner.actor_weights.grad_step(learner.actor_optimiser, learner.policy_loss(batch)[0], learner.cfg.actor_grad_norm_clip,
                                    only_these=True)

    for m, b in zip(nets, before):
        assert same(m, b)
    for p, gr in zip(learner.critic_params, grads):
        assert torch.equal(p.grad, gr)
    assert not same(mac, actor_before)
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in mac.parameters())


# ================================================================= actor gradients reach every agent
ACTOR_LEARNERS = {
    "facmac": ("facmac", {}),
    "jad3_individual": ("jad3", {"actor_update": "individual"}),
    "jad3_joint": ("jad3", {"actor_update": "joint"}),
    "iql_continuous": ("iql_continuous", {}),
    "maddpg": ("maddpg", {}),
}


@pytest.mark.parametrize("name", list(ACTOR_LEARNERS))
def test_actor_gradient_reaches_every_agents_weights(name):
    alg, extra = ACTOR_LEARNERS[name]
    cfg, mac, learner = build(alg, {"actor_groups": "individual", **extra})
    before = snapshot(mac)
    learner.train(make_batch(B=64, seed=9), 0)
    for layer in (mac.actor.fc1, mac.actor.fc2, mac.actor.fc3):
        assert layer.weight.shape[0] == 3  # one weight set per agent
        for a in range(3):
            assert layer.weight.grad[a].abs().sum() > 0, f"{name}: no actor gradient for agent {a}"
    for p, b in zip(mac.parameters(), before):
        for a in range(3):
            assert not torch.equal(p[a], b[a]), f"{name}: agent {a}'s actor weights did not move"


def test_facmac_actor_gradient_flows_through_q_tot_with_every_policy_action(monkeypatch):
    """eq. 47: ∂J/∂π_a = ∂Q_tot(π_1..π_N)/∂π_a with *all* actions from the current policies."""
    B = 8
    cfg, mac, learner = build("facmac", {"actor_groups": "individual"})
    batch = make_batch(B=B, seed=10)
    captured, grads = capture_policy_output(mac, monkeypatch)
    learner.train(batch, 0)
    (pi,), (pi_grad,) = captured, grads
    u = pi.detach().clone().requires_grad_(True)
    q_tot = learner.mix(learner.mixer, learner.q_agents(learner.critic, batch.obs, u), batch.state)[:, 0]
    (g,) = torch.autograd.grad(-q_tot.mean(), u)
    torch.testing.assert_close(pi_grad, g)
    assert (g.abs().sum(dim=(0, 2)) > 0).all()  # every agent's action gets a gradient


# ================================================================= target networks in the critic targets
def _facmac_y(learner, batch, actor, critic, mixer) -> torch.Tensor:
    """eq. 46 with the given networks: r + γ (1 − d) Q_tot(τ', π(τ'), s'), y_a per agent without a mixer."""
    with torch.no_grad():
        q = learner.q_agents(critic, batch.next_obs, actor(batch.next_obs))  # (B, 1, N)
        return learner.bootstrap(batch, learner.mix(mixer, q, batch.next_state)[:, 0])


def _jad3_y(learner, batch, actor, critic, mixer) -> torch.Tensor:
    """eq. 53 with the given networks and ξ = 0: min over the two approximations."""
    with torch.no_grad():
        q = learner.q_agents(critic, batch.next_obs, learner.mac.clip(actor(batch.next_obs)))  # (B, 2, N)
        return learner.bootstrap(batch, learner.mix(mixer, q, batch.next_state).min(dim=1).values)


def _spy_mse(module, monkeypatch) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Record (prediction, target) of every ``F.mse_loss`` call the learner module makes."""
    calls = []

    def mse_loss(pred, target):
        calls.append((pred.detach().clone(), target.detach().clone()))
        return F.mse_loss(pred, target)

    monkeypatch.setattr(module, "F", type("F", (), {"mse_loss": staticmethod(mse_loss)}))
    return calls


@pytest.mark.parametrize("alg", ["facmac", "iql_continuous", "jad3"])
def test_critic_target_uses_the_target_actor_critic_and_mixer(alg, monkeypatch):
    """y of eq. 46 (FACMAC, continuous IQL) and eq. 53 (JAD3) with every target network ≠ its
    online network: the critic regresses on the target networks' value, not the online ones'."""
    from decomarl.learners import facmac as facmac_module
    extra = {"target_sigma_start": 0.0, "target_sigma_finish": 0.0} if alg == "jad3" else {}
    cfg, mac, learner = build(alg, extra)
    perturb(learner.target_mac, learner.target_critic, learner.target_mixer)
    batch = make_batch(B=32, seed=12)
    y_of = _jad3_y if alg == "jad3" else _facmac_y
    y_ref = y_of(learner, batch, learner.target_mac, learner.target_critic, learner.target_mixer)
    live = ~batch.terminated.bool()
    wrong = {"online actor": y_of(learner, batch, mac, learner.target_critic, learner.target_mixer),
             "online critic": y_of(learner, batch, learner.target_mac, learner.critic, learner.target_mixer)}
    if learner.mixer is not None:
        wrong["online mixer"] = y_of(learner, batch, learner.target_mac, learner.target_critic, learner.mixer)
    for name, y_wrong in wrong.items():
        assert not torch.allclose(y_wrong[live], y_ref[live], atol=1e-3), f"the test cannot tell {name} apart"
    with torch.no_grad():
        q_ref = learner.mix(learner.mixer, learner.q_agents(learner.critic, batch.obs, batch.actions), batch.state)

    calls = _spy_mse(jad3_module if alg == "jad3" else facmac_module, monkeypatch)
    stats = learner.train(batch, 0)

    approx = [(q_ref[:, 0], calls[0])] + ([(q_ref[:, 1], calls[1])] if alg == "jad3" else [])
    for q_k, (pred, target) in approx:  # every approximation regresses on the one y
        torch.testing.assert_close(target, y_ref)
        torch.testing.assert_close(pred, q_k)
    assert stats["critic_loss"] == pytest.approx(sum(F.mse_loss(q_k, y_ref).item() for q_k, _ in approx), rel=1e-5)


def test_maddpg_critic_target_uses_the_target_actor_and_critic(monkeypatch):
    """eq. 44: y = r + γ (1 − d) Q(s', π'(o'); φ_targ) with target actor and critic ≠ online."""
    cfg, mac, learner = build("maddpg", {"critic_hidden_dim": 32})
    perturb(learner.target_mac, learner.target_critic)
    batch = make_batch(B=32, seed=13)

    def y_of(actor, critic):
        with torch.no_grad():
            return learner.bootstrap(batch, critic(batch.next_state, actor(batch.next_obs).flatten(-2)).squeeze(-1))

    y_ref = y_of(learner.target_mac, learner.target_critic)
    live = ~batch.terminated.bool()
    for name, y_wrong in {"online actor": y_of(mac, learner.target_critic),
                          "online critic": y_of(learner.target_mac, learner.critic)}.items():
        assert not torch.allclose(y_wrong[live], y_ref[live], atol=1e-3), f"the test cannot tell {name} apart"
    with torch.no_grad():
        q_ref = learner.critic(batch.state, batch.actions.flatten(-2)).squeeze(-1)

    calls = _spy_mse(maddpg_module, monkeypatch)
    stats = learner.train(batch, 0)
    (pred, target), = calls
    torch.testing.assert_close(target, y_ref)
    torch.testing.assert_close(pred, q_ref)
    assert stats["critic_loss"] == pytest.approx(F.mse_loss(q_ref, y_ref).item(), rel=1e-5)


# ================================================================= MADDPG
def test_maddpg_own_action_joint_hand_made():
    buf = torch.arange(2 * 3 * 2, dtype=torch.float32).reshape(2, 3, 2) + 1  # (B=2, N=3, A=2), all > 0
    pol = -buf * 10
    joint = maddpg_module.own_action_joint(buf, pol)
    assert joint.shape == (2, 3, 6)
    for b in range(2):
        for a in range(3):
            expected = buf[b].clone()
            expected[a] = pol[b, a]
            torch.testing.assert_close(joint[b, a], expected.flatten())
    # hand-written row 1 of sample 0: agents 0 and 2 from the buffer, agent 1 from its policy
    assert joint[0, 1].tolist() == [1.0, 2.0, -30.0, -40.0, 5.0, 6.0]
    # gradients: row a depends on π_a only, and on the buffer everywhere but slot a
    pol = pol.clone().requires_grad_(True)
    buf = buf.clone().requires_grad_(True)
    for a in range(3):
        gp, gb = torch.autograd.grad(maddpg_module.own_action_joint(buf, pol)[:, a].sum(), (pol, buf))
        mask = torch.zeros(3, dtype=torch.bool)
        mask[a] = True
        assert (gp[:, mask] == 1).all() and (gp[:, ~mask] == 0).all()
        assert (gb[:, mask] == 0).all() and (gb[:, ~mask] == 1).all()


def test_maddpg_actor_gradient_flows_only_through_each_agents_own_slot(monkeypatch):
    B, N = 16, 3
    cfg, mac, learner = build("maddpg", {"critic_hidden_dim": 32})
    batch = make_batch(B=B, seed=11)
    captured, grads = capture_policy_output(mac, monkeypatch)
    stats = learner.train(batch, 0)
    (pi,), (pi_grad,) = captured, grads
    # reference: agent a's loss term is -Q(s, u_buffer with u_a = π_a) / (B·N)
    expected_grad = torch.zeros_like(pi)
    values = []
    for a in range(N):
        u = batch.actions.clone()
        u[:, a] = pi[:, a].detach()
        u.requires_grad_(True)
        q = learner.critic(batch.state, u.flatten(-2)).squeeze(-1)
        values.append(q.detach())
        (g,) = torch.autograd.grad(q.sum(), u)
        expected_grad[:, a] = -g[:, a] / (B * N)
    torch.testing.assert_close(pi_grad, expected_grad)
    assert stats["actor_loss"] == pytest.approx(-torch.stack(values).mean().item(), rel=1e-5)
    # not the loss with every action from the policies
    q_all_pi = learner.critic(batch.state, pi.detach().flatten(-2)).mean().item()
    assert stats["actor_loss"] != pytest.approx(-q_all_pi, rel=1e-3)


# ================================================================= bootstrapping through truncation
@pytest.mark.parametrize("shape", [(), (2,), (2, 3)], ids=["q", "approx", "approx_agents"])
def test_bootstrap_keeps_gamma_next_q_unless_terminated(shape):
    cfg, mac, learner = build("jad3", {"gamma": 0.9})
    reward = torch.tensor([1.0, -2.0, 0.5])
    terminated = torch.tensor([0.0, 1.0, 0.0])  # sample 0 and 2: not terminal (e.g. a time-limit cut)
    batch = TransitionBatch(None, None, None, reward, terminated, None, None)
    next_q = torch.arange(3 * int(np.prod(shape)), dtype=torch.float32).reshape(3, *shape) + 10
    y = learner.bootstrap(batch, next_q)
    assert y.shape == next_q.shape
    torch.testing.assert_close(y[0], 1.0 + 0.9 * next_q[0])
    torch.testing.assert_close(y[1], torch.full_like(next_q[1], -2.0))
    torch.testing.assert_close(y[2], 0.5 + 0.9 * next_q[2])


def _pistonball_runner(monkeypatch, **overrides):
    cfg = make_cfg("jad3", "pistonball_continuous", {**QUIET, "env_args.n_pistons": 5, "batch_size_run": 1,
                                                     "test_nepisode": 1, "seed": 3, **overrides})
    runner = runners.get(cfg.runner)(cfg)
    mac = controllers.get(cfg.mac)(runner.info, cfg)
    runner.setup(mac)
    env = runner.vec.envs[0]
    log: list[tuple[bool, bool]] = []
    orig_step = env.step

    def step(actions):
        out = orig_step(actions)
        log.append((out[1], out[2]))
        return out

    monkeypatch.setattr(env, "step", step)
    return runner, env, log


def test_runner_stores_time_limit_end_as_not_terminated(monkeypatch):
    runner, env, log = _pistonball_runner(monkeypatch, **{"env_args.max_cycles": 5})
    chunk, returns = runner.run()
    assert chunk.n_samples == 5 and runner.t_env == 5
    assert log[-1] == (False, True), "the episode should end by the time limit"
    assert not any(te for te, _ in log)
    assert chunk.terminated.tolist() == [0.0] * 5


def test_runner_stores_real_terminal_as_terminated(monkeypatch):
    runner, env, log = _pistonball_runner(monkeypatch)
    orig_reset = env.reset

    def reset(seed=None):
        out = orig_reset(seed=seed)
        env._raw.ball.velocity = (-3000.0, 0.0)  # thrown at the left wall: it gets there this cycle
        return out

    monkeypatch.setattr(env, "reset", reset)
    chunk, returns = runner.run()
    assert log == [(True, False)], "the ball should reach the wall on the first cycle"
    assert chunk.terminated.tolist() == [1.0]
    assert chunk.n_samples == 1 and runner.t_env == 1


# ================================================================= exploration
BOX = EnvInfo(2, 3, 2, 10, "continuous", 2, (-2.0, 0.0), (1.0, 3.0))  # asymmetric Box, 2 dims per agent


def _mac(**overrides):
    cfg = make_cfg("jad3", "pistonball_continuous", {"seed": 0, "t_max": 1000, "sigma_start": 0.3,
                                                     "sigma_finish": 0.05, "start_steps": 100, **overrides})
    return controllers.get("continuous")(BOX, cfg)


def test_start_steps_are_uniform_in_the_box(monkeypatch):
    mac = _mac()
    low, high = torch.tensor(BOX.action_low), torch.tensor(BOX.action_high)
    monkeypatch.setattr(mac, "forward", lambda obs: high.expand(*obs.shape[:-1], 2))  # policy at the top
    obs = torch.randn(20000, 2, 3)
    for t in (0, 99):
        a = mac.select_actions(obs, None, t, test_mode=False)
        assert a.shape == (20000, 2, 2)
        assert (a >= low).all() and (a <= high).all()
        flat = a.reshape(-1, 2)
        torch.testing.assert_close(flat.mean(0), (low + high) / 2, atol=0.05, rtol=0)
        torch.testing.assert_close(flat.var(0), (high - low) ** 2 / 12, atol=0.0, rtol=0.05)
        assert (a == high).float().mean() < 0.01  # not the policy's action
    # from start_steps on: the policy (+ noise, clipped)
    a = mac.select_actions(obs, None, 100, test_mode=False)
    assert (a == high).float().mean() > 0.4


@pytest.mark.parametrize("anneal", [0, 500])
def test_exploration_sigma_decays_linearly(monkeypatch, anneal):
    mac = _mac(sigma_anneal_time=anneal, start_steps=0)
    steps = anneal or 1000
    centre = (torch.tensor(BOX.action_low) + torch.tensor(BOX.action_high)) / 2
    monkeypatch.setattr(mac, "forward", lambda obs: centre.expand(*obs.shape[:-1], 2))
    obs = torch.zeros(20000, 2, 3)
    for t, frac in [(0, 0.0), (steps // 2, 0.5), (steps, 1.0), (3 * steps, 1.0)]:
        sigma = 0.3 + frac * (0.05 - 0.3)
        assert mac.exploration(t)["sigma"] == pytest.approx(sigma)
        a = mac.select_actions(obs, None, t, test_mode=False).reshape(-1, 2)
        torch.testing.assert_close(a.mean(0), centre, atol=0.01, rtol=0)
        torch.testing.assert_close(a.std(0), torch.full((2,), sigma), atol=0, rtol=0.05)


def test_exploration_actions_are_clipped_to_the_box(monkeypatch):
    mac = _mac(start_steps=0, sigma_start=0.5, sigma_finish=0.5)
    low, high = torch.tensor(BOX.action_low), torch.tensor(BOX.action_high)
    obs = torch.zeros(5000, 2, 3)
    for value, bound in ((high + 5, high), (low - 5, low)):
        monkeypatch.setattr(mac, "forward", lambda o, v=value: v.expand(*o.shape[:-1], 2))
        a = mac.select_actions(obs, None, 0, test_mode=False)
        assert torch.equal(a, bound.expand_as(a))


def test_test_mode_is_deterministic_greedy_even_during_start_steps():
    mac = _mac(start_steps=10**6)
    obs = torch.randn(7, 2, 3)
    a1 = mac.select_actions(obs, None, 0, test_mode=True)
    a2 = mac.select_actions(obs, None, 0, test_mode=True)
    with torch.no_grad():
        torch.testing.assert_close(a1, mac(obs))
    assert torch.equal(a1, a2)
    low, high = torch.tensor(BOX.action_low), torch.tensor(BOX.action_high)
    assert (a1 >= low).all() and (a1 <= high).all()
    assert not torch.equal(a1, mac.select_actions(obs, None, 0, test_mode=False))


# ================================================================= grouped critics and actors
def _agent_critic_reference(critic: AgentCritic, obs, actions, groups: AgentGroups, copy: int):
    """Per-agent loop with copy ``copy``'s weights of each agent's group."""
    out = []
    for a in range(obs.shape[-2]):
        g = copy * groups.n_groups + int(groups.index[a])
        x = torch.cat([obs[..., a, :], actions[..., a, :]], -1)
        h = F.relu(x @ critic.fc1.weight[g] + critic.fc1.bias[g])
        h = F.relu(h @ critic.fc2.weight[g] + critic.fc2.bias[g])
        out.append((h @ critic.fc3.weight[g] + critic.fc3.bias[g])[..., 0])
    return torch.stack(out, -1)


@pytest.mark.parametrize("name", list(GROUPS))
def test_agent_critic_copies_equal_independent_per_copy_references(name):
    torch.manual_seed(0)
    groups = AgentGroups(GROUPS[name], 3)
    critic = AgentCritic(5, 2, groups, hidden_dim=8, copies=2)
    assert critic.fc1.weight.shape[0] == 2 * groups.n_groups
    g = torch.Generator().manual_seed(1)
    obs, act = torch.randn(4, 6, 3, 5, generator=g), torch.randn(4, 6, 3, 2, generator=g)
    q = critic(obs, act)
    assert q.shape == (4, 6, 2, 3)
    for k in range(2):
        torch.testing.assert_close(q[..., k, :], _agent_critic_reference(critic, obs, act, groups, k))
        # the same as a copies=1 critic holding copy k's weights
        single = AgentCritic(5, 2, groups, hidden_dim=8, copies=1)
        sl = slice(k * groups.n_groups, (k + 1) * groups.n_groups)
        with torch.no_grad():
            for ls, l2 in zip((single.fc1, single.fc2, single.fc3), (critic.fc1, critic.fc2, critic.fc3)):
                ls.weight.copy_(l2.weight[sl])
                ls.bias.copy_(l2.bias[sl])
        torch.testing.assert_close(q[..., k, :], single(obs, act)[..., 0, :])
    assert not torch.allclose(q[..., 0, :], q[..., 1, :])
    # copy 0's values depend on copy 0's weights only
    grads = torch.autograd.grad(q[..., 0, :].sum(), [critic.fc1.weight, critic.fc3.bias])
    for gr in grads:
        assert gr[: groups.n_groups].abs().sum() > 0 and (gr[groups.n_groups:] == 0).all()


@pytest.mark.parametrize("name", list(GROUPS))
def test_mlp_actor_equals_per_agent_reference(name):
    torch.manual_seed(0)
    groups = AgentGroups(GROUPS[name], 3)
    low, high = (-2.0, 0.0), (1.0, 3.0)
    actor = MLPActor(5, 2, groups, hidden_dim=8, low=low, high=high)
    obs = torch.randn(4, 6, 3, 5, generator=torch.Generator().manual_seed(2)) * 3
    out = actor(obs)
    assert out.shape == (4, 6, 3, 2)
    lo, hi = torch.tensor(low), torch.tensor(high)
    for a in range(3):
        g = int(groups.index[a])
        h = F.relu(obs[..., a, :] @ actor.fc1.weight[g] + actor.fc1.bias[g])
        h = F.relu(h @ actor.fc2.weight[g] + actor.fc2.bias[g])
        ref = (lo + hi) / 2 + (hi - lo) / 2 * torch.tanh(h @ actor.fc3.weight[g] + actor.fc3.bias[g])
        torch.testing.assert_close(out[..., a, :], ref)
    assert (out >= lo).all() and (out <= hi).all()


# ================================================================= ObsHistory
def test_obs_history_zeros_before_start_newest_first_reset_per_env():
    n_envs, N, O, A, K = 2, 3, 4, 1, 2
    h = ObsHistory(n_envs, N, O, A, K)
    assert feature_dim(O, A, K) == O + K * (O + A) == 14
    g = np.random.default_rng(0)
    o = [g.standard_normal((n_envs, N, O)).astype(np.float32) for _ in range(4)]
    u = [g.standard_normal((n_envs, N, A)).astype(np.float32) for _ in range(4)]
    f = h.features(o[0])
    assert f.shape == (n_envs, N, 14)
    np.testing.assert_array_equal(f[..., :O], o[0])
    assert (f[..., O:] == 0).all()  # nothing before the episode start
    h.push(o[0], u[0])
    f = h.features(o[1])
    np.testing.assert_array_equal(f[..., O:O + O + A], np.concatenate([o[0], u[0]], -1))
    assert (f[..., O + O + A:] == 0).all()
    h.push(o[1], u[1])
    h.push(o[2], u[2])
    f = h.features(o[3])
    np.testing.assert_array_equal(f[..., :O], o[3])
    np.testing.assert_array_equal(f[..., O:O + 5], np.concatenate([o[2], u[2]], -1))  # newest first
    np.testing.assert_array_equal(f[..., O + 5:], np.concatenate([o[1], u[1]], -1))  # the oldest dropped
    # reset env 1 only
    h.reset(np.array([1]))
    f = h.features(o[3])
    assert (f[1, :, O:] == 0).all()
    np.testing.assert_array_equal(f[0, :, O:O + 5], np.concatenate([o[2][0], u[2][0]], -1))
    # push to env 0 only
    h.push(o[3][[0]], u[3][[0]], np.array([0]))
    f = h.features(o[0])
    np.testing.assert_array_equal(f[0, :, O:O + 5], np.concatenate([o[3][0], u[3][0]], -1))
    assert (f[1, :, O:] == 0).all()
    # k = 0: the observation alone, as a copy
    h0 = ObsHistory(n_envs, N, O, A, 0)
    f0 = h0.features(o[0])
    np.testing.assert_array_equal(f0, o[0])
    assert f0 is not o[0]


def test_runner_feeds_obs_history_and_resets_it_each_episode(monkeypatch):
    runner, env, log = _pistonball_runner(monkeypatch, **{"env_args.max_cycles": 4, "obs_history": 2})
    assert runner.mac.input_dim == 4 + 2 * (4 + 1)
    for _ in range(2):  # two episodes: the history starts empty each time
        chunk, _ = runner.run()
        assert chunk.obs.shape == (4, 5, 14)
        assert (chunk.obs[0, :, 4:] == 0).all()
        np.testing.assert_array_equal(chunk.obs[1, :, 4:9], np.concatenate([chunk.obs[0, :, :4], chunk.actions[0]], -1))
        assert (chunk.obs[1, :, 9:] == 0).all()
        np.testing.assert_array_equal(chunk.obs[2, :, 9:], chunk.obs[1, :, 4:9])
        np.testing.assert_array_equal(chunk.next_obs[:-1], chunk.obs[1:])


# ================================================================= SingleAgentView
class FakeEnv(MultiAgentEnv):
    def __init__(self, discrete: bool, n_agents: int, n_actions: int) -> None:
        self.n, self.A = n_agents, n_actions
        self.info = (EnvInfo(n_agents, 2, 5, 9, "discrete", n_actions) if discrete else
                     EnvInfo(n_agents, 2, 5, 9, "continuous", n_actions, tuple(-1.0 - i for i in range(n_actions)),
                             tuple(1.0 + i for i in range(n_actions))))
        self.state = np.arange(5, dtype=np.float32) + 0.5
        self.received: list[np.ndarray] = []

    def reset(self, seed=None):
        return np.zeros((self.n, 2), np.float32), self.state.copy()

    def step(self, actions):
        self.received.append(np.asarray(actions))
        self.state = self.state + 1
        return 1.5, False, True, {}

    def get_obs(self):
        return np.zeros((self.n, 2), np.float32)

    def get_state(self):
        return self.state.copy()

    def get_env_info(self):
        return self.info


@pytest.mark.parametrize("n_agents, n_actions", [(3, 3), (4, 2), (1, 5)])
def test_single_agent_view_discrete_joint_index_decoding(n_agents, n_actions):
    env = FakeEnv(True, n_agents, n_actions)
    view = SingleAgentView(env)
    info = view.get_env_info()
    assert (info.n_agents, info.n_actions, info.action_type) == (1, n_actions ** n_agents, "discrete")
    seen = set()
    for j in range(n_actions ** n_agents):
        per = view.joint_to_actions(np.array([j]))
        # agent 0 is the most significant digit: j = Σ_i a_i · n^(N-1-i)
        assert sum(int(a) * n_actions ** (n_agents - 1 - i) for i, a in enumerate(per)) == j
        assert all(0 <= int(a) < n_actions for a in per)
        seen.add(tuple(int(a) for a in per))
    assert len(seen) == n_actions ** n_agents
    if (n_agents, n_actions) == (3, 3):
        assert view.joint_to_actions(np.array([[16]])).tolist() == [1, 2, 1]  # 16 = 1·9 + 2·3 + 1
    assert view.step(np.array([n_actions ** n_agents - 1])) == (1.5, False, True, {})
    assert env.received[-1].tolist() == [n_actions - 1] * n_agents


def test_single_agent_view_continuous_reshape_and_state_obs():
    env = FakeEnv(False, 3, 2)
    view = SingleAgentView(env)
    info = view.get_env_info()
    assert (info.n_agents, info.n_actions, info.obs_shape, info.state_shape) == (1, 6, 5, 5)
    assert info.action_low == (-1.0, -2.0) * 3 and info.action_high == (1.0, 2.0) * 3
    assert info.episode_limit == 9
    obs, state = view.reset(seed=0)
    assert obs.shape == (1, 5)
    np.testing.assert_array_equal(obs[0], state)
    view.step(np.arange(6, dtype=np.float32)[None])
    np.testing.assert_array_equal(env.received[-1], [[0, 1], [2, 3], [4, 5]])  # agent i: dims 2i, 2i+1
    np.testing.assert_array_equal(view.get_obs()[0], env.get_state())
    np.testing.assert_array_equal(view.get_state(), env.get_state())
    assert view.get_avail_actions().shape == (1, 6)


def test_single_agent_view_on_pistonball_via_config():
    from decomarl.runners.make_env import make_env
    cfg = make_cfg("td3", "pistonball_continuous", {"env_args.n_pistons": 4})
    env = make_env(cfg)
    try:
        assert isinstance(env, SingleAgentView)
        info = env.get_env_info()
        assert (info.n_agents, info.n_actions, info.obs_shape) == (1, 4, 4)
        obs, state = env.reset(seed=1000000)
        np.testing.assert_array_equal(obs[0], state)
        assert state.sum() >= 1  # the ball is over some piston
        env.step(np.zeros((1, 4)))
        np.testing.assert_array_equal(env.get_obs()[0], env.env.get_state())
    finally:
        env.close()
    cfg = make_cfg("qmix", "pistonball", {"env_args.n_pistons": 3, "single_agent_view": True})
    env = make_env(cfg)
    try:
        assert env.get_env_info().n_actions == 2 ** 3
        assert env.joint_to_actions(np.array([5])).tolist() == [1, 0, 1]
    finally:
        env.close()


@pytest.mark.parametrize("hypernet_layers", [1, 2])
def test_qmix_copies_equal_independent_mixers(hypernet_layers):
    """A ``copies=2`` mixer is two independent mixers, each with its own slice of every weight."""
    torch.manual_seed(0)
    kw = dict(mixing_embed_dim=6, hypernet_layers=hypernet_layers, hypernet_embed=5)
    twin = QMixer(3, 4, copies=2, **kw)
    g = torch.Generator().manual_seed(1)
    qs, s = torch.randn(7, 2, 3, generator=g), torch.randn(7, 4, generator=g)
    out = twin(qs, s)
    assert out.shape == (7, 2)
    for k in range(2):
        single = QMixer(3, 4, copies=1, **kw)
        with torch.no_grad():
            for (name, p1), (_, p2) in zip(single.named_parameters(), twin.named_parameters()):
                p1.copy_(p2[k : k + 1])
        torch.testing.assert_close(out[:, k], single(qs[:, k], s)[:, 0])
    assert not torch.allclose(out[:, 0], out[:, 1])
