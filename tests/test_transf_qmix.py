"""TransfQMIX (thesis §5.4): entity declarations, the transformer agent and mixer, TD(λ) in the
Q-learner, and learning on 5-piston Pistonball."""
from __future__ import annotations

import pytest
import torch

from decomarl.components.episode_buffer import EpisodeBatch
from decomarl.controllers.discrete import DiscreteController
from decomarl.envs.base import EnvInfo
from decomarl.envs.pistonball import PistonballEnv
from decomarl.errors import RunError
from decomarl.learners import q_learner as q_learner_module
from decomarl.learners.q_learner import QLearner
from decomarl.modules.agents.transformer_agent import TokenTransformer
from decomarl.modules.mixers.transformer_mixer import TransformerMixer

from conftest import make_cfg, random_pistonball_return, run_main, train_in_process


def pistonball_info(n: int) -> EnvInfo:
    env = PistonballEnv(n_pistons=n)
    info = env.get_env_info()
    env.close()
    return info


def random_batch(info: EnvInfo, B: int = 3, T: int = 6, seed: int = 0) -> EpisodeBatch:
    """Flag observations and states; episode 0 ends at T-3 (padded after), the others are cut at T."""
    g = torch.Generator().manual_seed(seed)
    N, A = info.n_agents, info.n_actions
    filled, term = torch.ones(B, T), torch.zeros(B, T)
    filled[0, T - 2:] = 0
    term[0, T - 3] = 1
    return EpisodeBatch(obs=torch.randint(0, 2, (B, T + 1, N, info.obs_shape), generator=g).float(),
                        state=torch.randint(0, 2, (B, T + 1, info.state_shape), generator=g).float(),
                        avail_actions=torch.ones(B, T + 1, N, A), actions=torch.randint(0, A, (B, T, N), generator=g),
                        reward=torch.randn(B, T, generator=g) * filled, terminated=term,
                        truncated=torch.zeros(B, T), filled=filled)


def test_pistonball_declares_entities_independent_of_n_pistons():
    for n in (5, 10):
        info = pistonball_info(n)
        assert (info.obs_entity_dim, info.state_entity_dim) == (4, 1)  # own 4 flags; one flag per piston
        assert info.obs_shape // info.obs_entity_dim == 1 and info.state_shape // info.state_entity_dim == n


def test_env_without_entities_is_a_one_line_error():
    cfg = make_cfg("transf_qmix", overrides={"env_args.n_pistons": 5})
    bare = EnvInfo(5, 4, 5, 125, "discrete", 2)  # declares no entities
    with pytest.raises(ValueError, match="declares none") as e:
        DiscreteController(bare, cfg)
    assert "\n" not in str(e.value) and isinstance(e.value, RunError)  # main.py prints it as one line
    with pytest.raises(ValueError, match="declares none"):
        TransformerMixer.from_config(bare, cfg)
    with pytest.raises(ValueError, match="agent_groups"):
        DiscreteController(pistonball_info(5), make_cfg("transf_qmix", overrides={"agent_groups": "individual"}))


def test_target_unroll_from_step_1_is_refused_for_the_transformer_mixer():
    """Its recurrent tokens read the agents' hidden states from step 0 (TransfQMIX unrolls from 0)."""
    from decomarl.learners.q_learner import QLearner
    QLearner.check_config(dict(make_cfg("transf_qmix")))
    QLearner.check_config(dict(make_cfg("qmix", overrides={"target_unroll_from": 1})))
    with pytest.raises(ValueError, match="target_unroll_from: 1 is for mixers of Q-values alone"):
        QLearner.check_config(dict(make_cfg("transf_qmix", overrides={"target_unroll_from": 1})))


def test_env_without_entities_is_refused_before_the_run_starts(tmp_path):
    """The config check runs the networks' own env checks: exit 2, one line, no run directory."""
    r = run_main(["--config=transf_qmix", "--env-config=pettingzoo", "with",
                  "env_args.env=pettingzoo.butterfly.cooperative_pong_v6", f"local_results_path={tmp_path / 'r'}"],
                 cwd=str(tmp_path))
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0, r.stderr
    assert "agent: transformer needs an env that declares its observation entities" in r.stderr
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("variant, recurrent", [("thesis", True), ("standard", True), ("standard", False)])
@pytest.mark.parametrize("with_hidden", [True, False])
def test_mixer_is_monotonic_and_mixes_each_step_on_its_own(variant, recurrent, with_hidden):
    torch.manual_seed(0)
    mixer = TransformerMixer(state_entity_dim=1, agent_hidden_dim=32, recurrent=recurrent, variant=variant)
    B, T, N = 4, 7, 5
    q = (3 * torch.randn(B, T, N)).requires_grad_(True)
    state, hid = torch.randn(B, T, N), (torch.randn(B, T, N, 32) if with_hidden else None)
    q_tot = mixer(q, state, hid)
    assert q_tot.shape == (B, T, 1)
    (grad,) = torch.autograd.grad(q_tot.sum(), q)  # Q_tot[b, t] reads q[b, t] only: ∂Q_tot[b, t]/∂Q_a[b, t]
    assert (grad >= 0).all() and (grad > 0).any()
    # the recurrent tokens never read Q: changing Q at step 0 leaves later Q_tot alone (the learner's
    # target mixer relies on it when it runs from s_0 with a placeholder Q there)
    q2 = q.detach().clone()
    q2[:, 0] += 10.0
    out2 = mixer(q2, state, hid)
    assert not torch.allclose(out2[:, 0], q_tot[:, 0])
    torch.testing.assert_close(out2[:, 1:], q_tot[:, 1:])


def test_thesis_attention_by_hand():
    """The thesis variant's blocks: heads ``embed`` wide, bias-free q/k/v, softmax(q kᵀ/√E) v, and
    every block's keys and values from the first block's input (not from the previous block)."""
    torch.manual_seed(0)
    E, H, M, L = 6, 2, 3, 4
    net = TokenTransformer(E, H, blocks=2, ff_mult=2, variant="thesis")
    x0 = torch.randn(M, L, E)

    def block(b, x, m):
        q = (x @ b.q.weight.t()).view(M, L, H, E)
        k, v = (m @ b.kv.weight.t()).view(M, L, 2, H, E).unbind(2)
        att = torch.softmax(torch.einsum("mlhe,mjhe->mhlj", q, k) / E ** 0.5, dim=-1)
        heads = torch.einsum("mhlj,mjhe->mlhe", att, v).reshape(M, L, H * E)
        y = torch.nn.functional.layer_norm(x + heads @ b.out.weight.t() + b.out.bias, (E,),
                                           b.norm1.weight, b.norm1.bias)
        ff = torch.relu(y @ b.ff1.weight.t() + b.ff1.bias) @ b.ff2.weight.t() + b.ff2.bias
        return torch.nn.functional.layer_norm(y + ff, (E,), b.norm2.weight, b.norm2.bias)

    want = block(net.layers[1], block(net.layers[0], x0, x0), x0)
    torch.testing.assert_close(net(x0), want, rtol=1e-5, atol=1e-5)
    standard_keys = block(net.layers[1], block(net.layers[0], x0, x0), block(net.layers[0], x0, x0))
    assert not torch.allclose(net(x0), standard_keys, atol=1e-3)


@pytest.mark.parametrize("variant", ["thesis", "standard"])
def test_n_out_computes_the_first_tokens_outputs_only(variant):
    """``n_out``: the last block's queries are the first ``n_out`` tokens; their outputs equal the
    full pass's (keys and values come from all tokens; in ``standard`` the earlier blocks still
    refine every token, in ``thesis`` no block needs the others' outputs)."""
    torch.manual_seed(2)
    net = TokenTransformer(8, 2, blocks=3, ff_mult=2, variant=variant)
    x = torch.randn(5, 7, 8)
    full = net(x)
    for n in (1, 4):
        part = net(x, n_out=n)
        assert part.shape == (5, n, 8)
        torch.testing.assert_close(part, full[:, :n], rtol=1e-6, atol=1e-6)


def test_thesis_mixer_reads_its_weights_from_the_tokens():
    """W1[a] = |ĥ^a|, b1 = ŵ^{b1}, W2 = |ŵ^{W2}|, b2 = relu(lin(ŵ^{b2})) at the first step (w_0 = 0)."""
    torch.manual_seed(1)
    mixer = TransformerMixer(state_entity_dim=1, agent_hidden_dim=8, embed=8, heads=2, blocks=1, variant="thesis")
    N, k = 3, 4
    q, state, hid = torch.randn(2, 1, N), torch.randn(2, 1, k), torch.randn(2, 1, N, 8)
    tokens = torch.cat([hid[:, 0], torch.zeros(2, 3, 8), mixer.embed_state(state[:, 0].unsqueeze(-1))], dim=1)
    out = mixer.transformer(tokens)
    w1, b1, w2 = out[:, :N].abs(), out[:, N], out[:, N + 1].abs()
    b2 = torch.relu(mixer.b2(out[:, N + 2]))
    want = (torch.nn.functional.elu(torch.einsum("mn,mne->me", q[:, 0], w1) + b1) * w2).sum(-1, keepdim=True) + b2
    torch.testing.assert_close(mixer(q, state, hid)[:, 0], want)


def test_monotonicity_check_can_fail_without_abs(monkeypatch):
    """The same check on the mixer with |·| removed finds a negative ∂Q_tot/∂Q_a."""
    torch.manual_seed(0)
    mixer = TransformerMixer(state_entity_dim=1, agent_hidden_dim=32)
    monkeypatch.setattr(torch.Tensor, "abs", lambda self: self)
    q = torch.randn(4, 7, 5, requires_grad=True)
    (grad,) = torch.autograd.grad(mixer(q, torch.randn(4, 7, 5), torch.randn(4, 7, 5, 32)).sum(), q)
    assert (grad < 0).any()


def test_same_weights_run_on_5_and_10_pistons():
    small, large = pistonball_info(5), pistonball_info(10)
    cfg5 = make_cfg("transf_qmix", overrides={"env_args.n_pistons": 5})
    cfg10 = make_cfg("transf_qmix", overrides={"env_args.n_pistons": 10})
    l5 = QLearner(DiscreteController(small, cfg5), small, cfg5)
    l10 = QLearner(DiscreteController(large, cfg10), large, cfg10)
    l10.mac.load_state_dict(l5.mac.state_dict())  # strict: the same names and shapes
    l10.mixer.load_state_dict(l5.mixer.state_dict())
    batch = random_batch(large)
    q, hid = l10.mac.q_sequence(batch, hidden=True)
    assert q.shape == (3, 7, 10, 2) and hid.shape == (3, 7, 10, 32)
    chosen = q[:, :-1].gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1)
    assert l10.mixer(chosen, batch.state[:, :-1], hid[:, :-1]).shape == (3, 6, 1)
    l10.mac.init_hidden(2)
    acts = l10.mac.select_actions(torch.zeros(2, 10, 4), torch.ones(2, 10, 2), 0, test_mode=True)
    assert acts.shape == (2, 10)
    # the weights are the 5-piston ones: on a 5-piston batch both builds give the same Q
    b5 = random_batch(small)
    torch.testing.assert_close(l10.mac.agent.forward_sequence(l5.mac.build_inputs(b5.obs, None),
                                                              l5.mac.agent.init_hidden(3)),
                               l5.mac.agent.forward_sequence(l5.mac.build_inputs(b5.obs, None),
                                                             l5.mac.agent.init_hidden(3)))
    l10.train(batch, 0)  # and it trains at 10


def _captured_targets(monkeypatch, alg: str, td_lambda: float, gamma: float = 0.9):
    """One update on a tiny batch; returns (batch, y the loss used, the target values V it bootstrapped from)."""
    small = {"transf_embed": 8, "transf_heads": 2, "transf_blocks": 1} if alg == "transf_qmix" else {"hidden_dim": 8}
    cfg = make_cfg(alg, overrides={"env_args.n_pistons": 3, "td_lambda": td_lambda, "gamma": gamma, **small})
    info = pistonball_info(3)
    learner = QLearner(DiscreteController(info, cfg), info, cfg)
    seen = {}
    real_mix, real_mse = learner._target_mix, q_learner_module.masked_mse

    def target_mix(*a):
        seen["V"] = real_mix(*a)
        return seen["V"]

    def mse(pred, target, mask):
        seen["y"] = target
        return real_mse(pred, target, mask)

    monkeypatch.setattr(learner, "_target_mix", target_mix)
    monkeypatch.setattr(q_learner_module, "masked_mse", mse)
    batch = random_batch(info, B=2, T=4, seed=3)
    learner.train(batch, 0)
    return batch, seen["y"], seen["V"]


@pytest.mark.parametrize("alg", ["transf_qmix", "qmix"])
def test_learner_td_lambda_targets_by_hand(monkeypatch, alg):
    gamma, lam = 0.9, 0.6
    batch, y, V = _captured_targets(monkeypatch, alg, lam, gamma)
    r, term = batch.reward, batch.terminated
    # episode 0: steps 0, 1 real, 1 terminal, 2 and 3 padded; episode 1 is cut after step 3
    g01 = r[0, 1]  # terminal: no bootstrap
    g00 = r[0, 0] + gamma * ((1 - lam) * V[0, 0] + lam * g01)
    torch.testing.assert_close(y[0, :2], torch.stack([g00, g01]))
    g13 = r[1, 3] + gamma * V[1, 3]  # the cut bootstraps fully from V(s_4)
    g12 = r[1, 2] + gamma * ((1 - lam) * V[1, 2] + lam * g13)
    g11 = r[1, 1] + gamma * ((1 - lam) * V[1, 1] + lam * g12)
    g10 = r[1, 0] + gamma * ((1 - lam) * V[1, 0] + lam * g11)
    torch.testing.assert_close(y[1], torch.stack([g10, g11, g12, g13]))
    assert term[0, 1] == 1 and not torch.allclose(y[1], r[1] + gamma * V[1])  # λ really changed the target


@pytest.mark.parametrize("alg", ["transf_qmix", "qmix"])
def test_learner_td_lambda_zero_is_the_one_step_target(monkeypatch, alg):
    batch, y, V = _captured_targets(monkeypatch, alg, 0.0)
    torch.testing.assert_close(y, batch.reward + 0.9 * (1 - batch.terminated) * V)


# --- learning ------------------------------------------------------------------------------------
# As tests/test_learning_discrete.py: 4000 env steps (ε 1 -> 0.05 over 2000), batch 8, soft targets
# τ 0.05, greedy test on the 25 test seeds; the thesis's TransfQMIX (recurrent mixer, TD(λ 0.6),
# clip 500) but lr 1e-3 instead of 5e-4 and two updates per episode (too few updates in 4k steps
# otherwise). With one update per episode 4k steps is enough only for some seeds, and which ones
# is a matter of float rounding (two runs whose updates differ at rounding level part after some
# tens of updates): seeds 1–7 gave 25.9, 24.0, 35.3, 63.5, 13.4, 62.7, 96.8, one of seven above the
# threshold (69.5: halfway from the random policy's 42.0 to 97). With two updates per episode
# (`updates_per_round: 2`) seeds 1–6 give 96.6, 92.4, 92.2, 96.3, 66.5, 97.2: five of six, so a
# change at rounding level no longer decides the outcome. The test runs seed 1.

N_PISTONS = 5
TEST_SEEDS = range(1_000_000, 1_000_025)
LEARN = {
    "env_args.n_pistons": N_PISTONS, "t_max": 4000, "epsilon_anneal_time": 2000, "batch_size": 8,
    "target_update_mode": "soft", "target_tau": 0.05, "test_interval": 4000, "log_interval": 4000,
    "save_model": False, "use_tensorboard": False, "use_tqdm": False, "seed": 1, "lr": 0.001,
    "updates_per_round": 2,
    "obs_last_action": True,  # the saved configuration has none; with it this 4k-step run is surer
}


def random_return(rollouts: int = 2, seed: int = 0) -> float:
    """Mean return of uniformly random actions on the test seeds."""
    return random_pistonball_return(N_PISTONS, rollouts, seed)



@pytest.mark.slow
def test_transf_qmix_beats_random_policy():
    baseline = random_return()
    cfg = make_cfg("transf_qmix", overrides=LEARN)
    assert cfg.test_seed == TEST_SEEDS[0] and cfg.test_nepisode == len(TEST_SEEDS)
    result, logger = train_in_process(cfg)
    assert result["t_env"] >= LEARN["t_max"] and "loss" in logger.recent
    threshold = (baseline + 97.0) / 2  # halfway to about optimal, as tests/test_learning_discrete.py
    assert result["test_return_mean"] > threshold, (result["test_return_mean"], baseline)
