"""Maths on hand-made tensors: mixers, TD targets, schedules, grouping, grouped layers, target
updates, ε-greedy, and the Q-learner's target on a hand-made EpisodeBatch (target networks
perturbed away from the online ones; double-Q and plain max)."""
from __future__ import annotations

import copy

import pytest
import torch
import torch.nn as nn

from decomarl.components.action_selectors import epsilon_greedy
from decomarl.components.episode_buffer import EpisodeBatch
from decomarl.envs.base import EnvInfo
from decomarl.learners import q_learner as q_learner_module
from decomarl.learners.targets import TargetUpdater, hard_update, masked_mse, soft_update, td_target
from decomarl.modules.agents.rnn_agent import RNNAgent
from decomarl.modules.grouped import GroupedGRUCell, GroupedLinear
from decomarl.modules.grouping import AgentGroups
from decomarl.modules.mixers.qmix import QMixer
from decomarl.modules.mixers.vdn import VDNMixer
from decomarl.utils.schedules import LinearSchedule

from conftest import make_cfg

GROUP_SPECS = {
    "shared": ("shared", [0, 0, 0, 0, 0]),
    "individual": ("individual", [0, 1, 2, 3, 4]),
    "two_groups": ([[0, 4], [1, 2, 3]], [0, 1, 1, 1, 0]),
}


# --------------------------------------------------------------------------------------------- mixers
def test_vdn_is_the_sum_of_agent_qs():
    g = torch.Generator().manual_seed(0)
    qs = torch.randn(4, 7, 5, generator=g)
    states = torch.randn(4, 7, 3, generator=g)
    out = VDNMixer(5, 3)(qs, states)
    assert out.shape == (4, 7, 1)
    expected = qs[..., 0] + qs[..., 1] + qs[..., 2] + qs[..., 3] + qs[..., 4]
    torch.testing.assert_close(out.squeeze(-1), expected)


def _qmix_grads(mixer: QMixer, seed: int, batch: int = 256, n_agents: int = 5, state_dim: int = 7):
    g = torch.Generator().manual_seed(seed)
    qs = (3 * torch.randn(batch, n_agents, generator=g)).requires_grad_(True)
    states = 3 * torch.randn(batch, state_dim, generator=g)
    q_tot = mixer(qs, states)
    assert q_tot.shape == (batch, 1)
    # each sample's Q_tot depends only on its own Q_a, so the grad of the sum is per-sample ∂Q_tot/∂Q_a
    (grad,) = torch.autograd.grad(q_tot.sum(), qs)
    return grad


@pytest.mark.parametrize("hypernet_layers", [1, 2])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_qmix_is_monotonic_in_every_agent_q(hypernet_layers, seed):
    torch.manual_seed(seed)
    mixer = QMixer(5, 7, mixing_embed_dim=8, hypernet_layers=hypernet_layers, hypernet_embed=16, monotonic=True)
    grad = _qmix_grads(mixer, seed)
    assert (grad >= 0).all(), f"min ∂Q_tot/∂Q_a = {grad.min().item()}"
    assert (grad > 0).any()  # not trivially zero


@pytest.mark.parametrize("hypernet_layers", [1, 2])
def test_qmix_non_monotonic_can_have_negative_gradients(hypernet_layers):
    torch.manual_seed(0)
    mixer = QMixer(5, 7, mixing_embed_dim=8, hypernet_layers=hypernet_layers, hypernet_embed=16, monotonic=False)
    grad = _qmix_grads(mixer, 0)
    assert (grad < 0).any(), "monotonic=False should allow ∂Q_tot/∂Q_a < 0"


def test_qmix_keeps_leading_dims_and_matches_flat_call():
    torch.manual_seed(0)
    mixer = QMixer(3, 4, mixing_embed_dim=6)
    qs, states = torch.randn(2, 5, 3), torch.randn(2, 5, 4)
    out = mixer(qs, states)
    assert out.shape == (2, 5, 1)
    torch.testing.assert_close(out.reshape(-1, 1), mixer(qs.reshape(-1, 3), states.reshape(-1, 4)))


def test_qmix_rejects_bad_hypernet_layers():
    with pytest.raises(ValueError, match="hypernet_layers"):
        QMixer(3, 4, hypernet_layers=3)


# --------------------------------------------------------------------------------------- TD targets
def test_td_target_bootstraps_through_truncation_not_termination():
    reward = torch.tensor([[1.0, 2.0, 3.0]])
    next_v = torch.tensor([[10.0, 20.0, 30.0]])
    terminated = torch.tensor([[0.0, 0.0, 1.0]])
    y = td_target(reward, terminated, next_v, gamma=0.5)
    torch.testing.assert_close(y, torch.tensor([[1.0 + 5.0, 2.0 + 10.0, 3.0]]))
    # a truncated (time-limit) last step is *not* terminated: it still bootstraps
    y_trunc = td_target(reward, torch.zeros_like(terminated), next_v, gamma=0.5)
    assert y_trunc[0, 2].item() == pytest.approx(3.0 + 15.0)


def test_masked_mse_ignores_padding():
    pred = torch.tensor([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    target = torch.tensor([[2.0, 2.0, 5.0], [1.0, 1e6, -1e6]])
    mask = torch.tensor([[1.0, 1.0, 1.0], [1.0, 0.0, 0.0]])
    # squared errors on the 4 real entries: 1, 0, 4, 1
    assert masked_mse(pred, target, mask).item() == pytest.approx(6.0 / 4)
    assert masked_mse(pred, target, torch.zeros_like(mask)).item() == 0.0


# ----------------------------------------------------------------------------------------- schedule
@pytest.mark.parametrize("start, finish, steps", [(1.0, 0.05, 1000), (0.5, 1.0, 10)])
def test_linear_schedule(start, finish, steps):
    s = LinearSchedule(start, finish, steps)
    assert s(0) == pytest.approx(start)
    assert s(steps // 2) == pytest.approx(start + (finish - start) * (steps // 2) / steps)
    assert s(steps // 2) == pytest.approx((start + finish) / 2)
    assert s(steps) == pytest.approx(finish)
    assert s(steps * 10) == pytest.approx(finish)  # constant past the end
    assert s(-5) == pytest.approx(start)


def test_linear_schedule_with_no_steps_is_finish():
    assert LinearSchedule(1.0, 0.05, 0)(0) == pytest.approx(0.05)


# ----------------------------------------------------------------------------------------- grouping
@pytest.mark.parametrize("name", list(GROUP_SPECS))
def test_agent_groups_index(name):
    spec, index = GROUP_SPECS[name]
    groups = AgentGroups(spec, 5)
    assert groups.index.tolist() == index
    assert groups.n_groups == max(index) + 1
    assert groups.shared == (name == "shared")


@pytest.mark.parametrize("spec", [
    [[0, 1], [2]],              # misses agents 3, 4
    [[0, 1], [1, 2, 3, 4]],     # agent 1 twice
    [[0, 1, 2, 3, 4, 5]],       # agent 5 does not exist
    [[-1, 0, 1, 2, 3]],
    [0, 1, 2, 3, 4],            # not a list of lists
    "bogus",
    None,
])
def test_agent_groups_rejects_bad_specs(spec):
    with pytest.raises(ValueError, match="my_key"):
        AgentGroups(spec, 5, "my_key")


# ------------------------------------------------------------------------------ grouped layers
def _group_of(name: str) -> tuple[AgentGroups, list[int]]:
    spec, index = GROUP_SPECS[name]
    return AgentGroups(spec, 5), index


@pytest.mark.parametrize("name", list(GROUP_SPECS))
def test_grouped_linear_equals_per_agent_loop(name):
    groups, index = _group_of(name)
    torch.manual_seed(0)
    layer = GroupedLinear(6, 3, groups)
    with torch.no_grad():  # distinct weights per group, so a wrong gather would show
        layer.weight.copy_(torch.randn_like(layer.weight))
        layer.bias.copy_(torch.randn_like(layer.bias))
    x = torch.randn(2, 4, 5, 6)
    y = layer(x)
    assert y.shape == (2, 4, 5, 3)
    for a in range(5):
        g = index[a]
        ref = x[..., a, :] @ layer.weight[g] + layer.bias[g]
        torch.testing.assert_close(y[..., a, :], ref, rtol=1e-5, atol=1e-5)


def _ref_gru_cells(cell: GroupedGRUCell, n_groups: int) -> list[nn.GRUCell]:
    """One nn.GRUCell per group holding that group's weights."""
    refs = []
    for g in range(n_groups):
        ref = nn.GRUCell(cell.ih.in_features, cell.hidden_size)
        with torch.no_grad():
            ref.weight_ih.copy_(cell.ih.weight[g].t())
            ref.weight_hh.copy_(cell.hh.weight[g].t())
            ref.bias_ih.copy_(cell.ih.bias[g])
            ref.bias_hh.copy_(cell.hh.bias[g])
        refs.append(ref)
    return refs


@pytest.mark.parametrize("name", list(GROUP_SPECS))
def test_grouped_gru_cell_equals_per_agent_gru_cells(name):
    groups, index = _group_of(name)
    torch.manual_seed(1)
    cell = GroupedGRUCell(6, 8, groups)
    refs = _ref_gru_cells(cell, groups.n_groups)
    x, h = torch.randn(3, 5, 6), torch.randn(3, 5, 8)
    out = cell(x, h)
    assert out.shape == (3, 5, 8)
    for a in range(5):
        torch.testing.assert_close(out[:, a], refs[index[a]](x[:, a], h[:, a]), rtol=1e-5, atol=1e-5)

    # whole sequences: (B, T, N, in)
    xs, h0 = torch.randn(2, 4, 5, 6), torch.randn(2, 5, 8)
    hs = cell.sequence(xs, h0)
    assert hs.shape == (2, 4, 5, 8)
    for a in range(5):
        ha = h0[:, a]
        for t in range(4):
            ha = refs[index[a]](xs[:, t, a], ha)
            torch.testing.assert_close(hs[:, t, a], ha, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("name", list(GROUP_SPECS))
def test_rnn_agent_forward_sequence_equals_per_agent_reference(name):
    groups, index = _group_of(name)
    torch.manual_seed(2)
    agent = RNNAgent(input_dim=6, n_actions=3, groups=groups, hidden_dim=8)
    with torch.no_grad():
        for p in agent.parameters():
            p.copy_(torch.randn_like(p) * 0.5)
    refs = _ref_gru_cells(agent.rnn, groups.n_groups)
    B, T = 2, 4
    inputs = torch.randn(B, T, 5, 6)
    q = agent.forward_sequence(inputs, agent.init_hidden(B))
    assert q.shape == (B, T, 5, 3)

    # step-by-step forward agrees with the sequence forward
    h = agent.init_hidden(B)
    for t in range(T):
        q_t, h = agent(inputs[:, t], h)
        torch.testing.assert_close(q_t, q[:, t], rtol=1e-5, atol=1e-5)

    # per-agent loop with each agent's own group weights
    for a in range(5):
        g = index[a]
        ha = torch.zeros(B, 8)
        for t in range(T):
            z = torch.relu(inputs[:, t, a] @ agent.fc1.weight[g] + agent.fc1.bias[g])
            ha = refs[g](z, ha)
            q_ref = ha @ agent.fc2.weight[g] + agent.fc2.bias[g]
            torch.testing.assert_close(q[:, t, a], q_ref, rtol=1e-4, atol=1e-5)


def test_group_weights_are_not_shared_across_groups():
    """Changing group 1's weights must change agents 1..3 only."""
    groups, _ = _group_of("two_groups")
    torch.manual_seed(0)
    layer = GroupedLinear(4, 2, groups)
    x = torch.randn(3, 5, 4)
    before = layer(x).detach()
    with torch.no_grad():
        layer.weight[1] += 1.0
    after = layer(x).detach()
    changed = (after - before).abs().amax(dim=(0, 2)) > 1e-6
    assert changed.tolist() == [False, True, True, True, False]


# -------------------------------------------------------------------------------- target updates
def _pair(seed: int = 0) -> tuple[nn.Module, nn.Module]:
    torch.manual_seed(seed)
    online = nn.Sequential(nn.Linear(3, 4), nn.ReLU(), nn.Linear(4, 2))
    target = copy.deepcopy(online)
    with torch.no_grad():
        for p in target.parameters():
            p.add_(torch.randn_like(p))
    return target, online


def test_soft_update_is_polyak_average():
    target, online = _pair()
    before = [p.clone() for p in target.parameters()]
    soft_update(target, online, 0.1)
    for t, b, o in zip(target.parameters(), before, online.parameters()):
        torch.testing.assert_close(t, 0.9 * b + 0.1 * o)


def test_hard_update_copies():
    target, online = _pair()
    hard_update(target, online)
    for t, o in zip(target.parameters(), online.parameters()):
        assert torch.equal(t, o)


def test_target_updater_hard_every_interval_soft_every_update():
    target, online = _pair()
    hard = TargetUpdater("hard", 3, 0.5)
    before = [p.clone() for p in target.parameters()]
    for n in (1, 2):
        hard(n, [(target, online)])
        assert all(torch.equal(t, b) for t, b in zip(target.parameters(), before))
    hard(3, [(target, online)])
    assert all(torch.equal(t, o) for t, o in zip(target.parameters(), online.parameters()))

    target, online = _pair()
    before = [p.clone() for p in target.parameters()]
    TargetUpdater("soft", 1000, 0.25)(1, [(target, online)])
    for t, b, o in zip(target.parameters(), before, online.parameters()):
        torch.testing.assert_close(t, 0.75 * b + 0.25 * o)
    with pytest.raises(ValueError, match="target_update_mode"):
        TargetUpdater("sometimes", 1, 0.1)


# ------------------------------------------------------------------------------------ ε-greedy
def _q_and_avail(n: int = 4000, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    q = torch.randn(n, 4, generator=g)
    q[:, 3] = 100.0  # the best action by far, but never available
    avail = (torch.rand(n, 4, generator=g) < 0.6).float()
    avail[:, 3] = 0
    avail[torch.arange(n), torch.randint(0, 3, (n,), generator=g)] = 1  # at least one available
    return q, avail


def test_epsilon_zero_is_greedy_over_available_actions():
    q, avail = _q_and_avail()
    actions = epsilon_greedy(q, avail, 0.0, torch.Generator().manual_seed(0))
    expected = q.masked_fill(avail == 0, float("-inf")).argmax(-1)
    assert torch.equal(actions, expected)


def test_epsilon_one_picks_only_available_actions_uniformly():
    q, avail = _q_and_avail()
    actions = epsilon_greedy(q, avail, 1.0, torch.Generator().manual_seed(0))
    assert (avail.gather(-1, actions.unsqueeze(-1)) == 1).all()
    assert (actions != 3).all()
    # rows where all three actions 0..2 are available: roughly uniform
    rows = avail[:, :3].sum(-1) == 3
    counts = torch.bincount(actions[rows], minlength=4)[:3].float() / rows.sum()
    assert torch.allclose(counts, torch.full((3,), 1 / 3), atol=0.06), counts


def test_epsilon_half_mixes_greedy_and_random():
    q, avail = _q_and_avail()
    greedy = epsilon_greedy(q, avail, 0.0)
    actions = epsilon_greedy(q, avail, 0.5, torch.Generator().manual_seed(1))
    assert (avail.gather(-1, actions.unsqueeze(-1)) == 1).all()
    # P(greedy) = 0.5 + 0.5 / n_available
    expected = (0.5 + 0.5 / avail.sum(-1)).mean().item()
    assert (actions == greedy).float().mean().item() == pytest.approx(expected, abs=0.03)
    again = epsilon_greedy(q, avail, 0.5, torch.Generator().manual_seed(1))
    assert torch.equal(actions, again)  # reproducible from the generator


# ----------------------------------------------------------- Q-learner target on a hand-made batch
N_AGENTS, N_ACTIONS, OBS, STATE, T = 2, 3, 4, 2, 3
INFO = EnvInfo(N_AGENTS, OBS, STATE, T, "discrete", N_ACTIONS)


def _batch(pad_reward: float = 0.0) -> EpisodeBatch:
    """Episode 0: 3 steps, cut by the time limit at t=2. Episode 1: terminal at t=1, then padding."""
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(2, T + 1, N_AGENTS, OBS, generator=g)
    state = torch.randn(2, T + 1, STATE, generator=g)
    avail = torch.ones(2, T + 1, N_AGENTS, N_ACTIONS)
    avail[0, 1, 0, 2] = 0  # an unavailable next action must not be bootstrapped from
    actions = torch.randint(0, N_ACTIONS, (2, T, N_AGENTS), generator=g)
    reward = torch.tensor([[1.0, -0.5, 2.0], [0.5, 3.0, pad_reward]])
    terminated = torch.tensor([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    truncated = torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    filled = torch.tensor([[1.0, 1.0, 1.0], [1.0, 1.0, 0.0]])
    return EpisodeBatch(obs=obs, state=state, avail_actions=avail, actions=actions, reward=reward,
                        terminated=terminated, truncated=truncated, filled=filled)


def _learner(alg: str, **extra):
    from decomarl.registry import controllers, learners
    cfg = make_cfg(alg, overrides={"gamma": 0.9, "double_q": True, "hidden_dim": 16, "seed": 0,
                                   "standardise_rewards": False, "agent_groups": "shared",
                                   "env_args.n_pistons": N_AGENTS, **extra})
    torch.manual_seed(0)
    mac = controllers.get(cfg.mac)(INFO, cfg)
    learner = learners.get(cfg.learner)(mac, INFO, cfg)
    return learner, cfg


def perturb(*modules, scale: float = 0.5, seed: int = 123) -> None:
    """Add N(0, scale²) noise to every parameter of ``modules`` (``None`` skipped), so a target
    network differs from the online one it was copied from."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in modules:
            for p in (m.parameters() if m is not None else ()):
                p.add_(scale * torch.randn(p.shape, generator=g))


def _stepped_q(mac, batch: EpisodeBatch, start: int) -> torch.Tensor:
    """Q_a at steps 1..T by the acting path, one step at a time: the recurrence starts at step
    ``start`` from the initial hidden state (the last action fed is the real one): (B, T, N, A)."""
    h, qs = mac.agent.init_hidden(batch.obs.shape[0]), []
    for t in range(start, T + 1):
        q, h = mac.agent(mac.build_inputs(batch.obs[:, t], batch.actions[:, t - 1] if t else None), h)
        qs.append(q)
    return torch.stack(qs, 1)[:, 1 - start:]


def _next_values(learner, batch: EpisodeBatch, mac, mixer, double_q: bool, start: int = 0) -> torch.Tensor:
    """max_u' (or double-Q: at argmax_u' of the online Q_a) of ``mac``'s Q_a at t+1 (its
    recurrence from step ``start``), mixed by ``mixer``: (B, T) with a mixer, (B, T, N) without."""
    with torch.no_grad():
        nxt_avail = batch.avail_actions[:, 1:]
        q_next = _stepped_q(mac, batch, start).masked_fill(nxt_avail == 0, float("-inf"))
        if double_q:
            q_online = _stepped_q(learner.mac, batch, 0).masked_fill(nxt_avail == 0, float("-inf"))
            best = q_online.argmax(-1, keepdim=True)
            assert not (best[0, 0, 0] == 2)  # the unavailable action is never picked
            next_q = q_next.gather(-1, best).squeeze(-1)  # (B, T, N)
        else:
            next_q = q_next.max(-1).values
        return mixer(next_q, batch.state[:, 1:]).squeeze(-1) if mixer is not None else next_q


@pytest.mark.parametrize("start", [0, 1], ids=["unroll_from_0", "unroll_from_1"])
@pytest.mark.parametrize("double_q", [True, False], ids=["double_q", "max"])
@pytest.mark.parametrize("alg", ["qmix", "vdn", "iql"])
def test_q_learner_target_bootstraps_through_truncation(alg, double_q, start, monkeypatch):
    learner, cfg = _learner(alg, double_q=double_q, target_unroll_from=start)
    perturb(learner.target_mac, learner.target_mixer)  # φ_targ ≠ φ, so a swap of the two shows
    batch = _batch()
    gamma = 0.9

    # the reference target, computed before the update with the learner's own target networks
    next_v = _next_values(learner, batch, learner.target_mac, learner.target_mixer, double_q, start)
    r = batch.reward if learner.mixer is not None else batch.reward.unsqueeze(-1)
    term = batch.terminated if learner.mixer is not None else batch.terminated.unsqueeze(-1)
    y_ref = r + gamma * (1 - term) * next_v
    # what a learner bootstrapping from the wrong networks (or the other max) would give
    live = (batch.filled * (1 - batch.terminated)).bool()  # steps that bootstrap
    wrong = {"online mac": _next_values(learner, batch, learner.mac, learner.target_mixer, double_q, start),
             "other max": _next_values(learner, batch, learner.target_mac, learner.target_mixer, not double_q, start),
             "other unroll start": _next_values(learner, batch, learner.target_mac, learner.target_mixer, double_q,
                                                1 - start)}
    if learner.mixer is not None and alg == "qmix":
        wrong["online mixer"] = _next_values(learner, batch, learner.target_mac, learner.mixer, double_q, start)
    for name, v in wrong.items():
        assert not torch.allclose(v[live], next_v[live], atol=1e-3), f"the test cannot tell {name} apart"

    seen = {}
    real = q_learner_module.masked_mse

    def spy(pred, target, mask):
        seen.update(pred=pred.detach().clone(), target=target.detach().clone(), mask=mask.clone())
        return real(pred, target, mask)

    monkeypatch.setattr(q_learner_module, "masked_mse", spy)
    stats = learner.train(batch, t_env=0)
    y, mask = seen["target"], seen["mask"]
    if learner.mixer is None:
        assert y.shape == (2, T, N_AGENTS)
    else:
        assert y.shape == (2, T)

    # padding masked out, real steps kept
    assert mask[1, 2].sum() == 0 and (mask[0] == 1).all() and (mask[1, :2] == 1).all()
    # truncated step (episode 0, t=2) bootstraps: y = r + γ V(s'), V(s') really non-zero
    torch.testing.assert_close(y[0, 2], y_ref[0, 2], rtol=1e-5, atol=1e-5)
    assert (next_v[0, 2].abs() > 1e-4).all()
    assert ((y[0, 2] - r[0, 2]).abs() > 1e-5).all()
    # terminated step (episode 1, t=1): y = r exactly
    torch.testing.assert_close(y[1, 1], r[1, 1].expand_as(y[1, 1]), rtol=0, atol=0)
    # all real steps
    m = mask.bool()
    torch.testing.assert_close(y[m], y_ref[m], rtol=1e-5, atol=1e-5)
    # returned stats are consistent with that target and the masked loss
    assert stats["target_mean"] == pytest.approx(float(y[m].mean()), rel=1e-5, abs=1e-6)
    assert stats["loss"] == pytest.approx(float(((seen["pred"] - y)[m] ** 2).mean()), rel=1e-5)


@pytest.mark.parametrize("alg", ["qmix", "iql"])
def test_q_learner_loss_ignores_padding(alg):
    l1, _ = _learner(alg)
    l2, _ = _learner(alg)
    s1 = l1.train(_batch(pad_reward=0.0), t_env=0)
    s2 = l2.train(_batch(pad_reward=1e6), t_env=0)
    assert s1["loss"] == pytest.approx(s2["loss"], rel=1e-6)
    assert s1["target_mean"] == pytest.approx(s2["target_mean"], rel=1e-6)


def test_soft_update_of_parameter_free_module_is_a_no_op():
    # the VDN mixer has no parameters; a soft update of its target must not fail
    soft_update(VDNMixer(3, 2), VDNMixer(3, 2), 0.1)


@pytest.mark.parametrize("alg", ["qmix", "vdn", "iql"])
@pytest.mark.parametrize("mode", ["soft", "hard"])
def test_q_learner_target_update_modes(alg, mode):
    learner, _ = _learner(alg, target_update_mode=mode, target_tau=0.25, target_update_interval=2)
    target_before = {k: v.clone() for k, v in learner.target_mac.state_dict().items()}
    learner.train(_batch(), t_env=0)
    online = learner.mac.state_dict()
    target = learner.target_mac.state_dict()
    moved = [k for k in target if not torch.equal(online[k], target_before[k])]
    assert moved  # the update changed the online weights
    for k in moved:
        if mode == "soft":  # polyak step towards the new online weights
            torch.testing.assert_close(target[k], 0.75 * target_before[k] + 0.25 * online[k])
        else:  # hard: untouched until update 2, then a copy
            assert torch.equal(target[k], target_before[k])
    if mode == "hard":
        learner.train(_batch(), t_env=0)
        for k, v in learner.mac.state_dict().items():
            assert torch.equal(learner.target_mac.state_dict()[k], v)
