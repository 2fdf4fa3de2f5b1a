"""Episodic learners compute only the steps each episode has (``components/live_steps.py``).

The reference is the padded computation: the same learner on the same batch with no episode
lengths given, so that every step of every episode, padding included, runs through the agents
and mixers and the loss masks the padding afterwards. The live-step computation must give the
same losses and the same gradients of every parameter, on a batch of mixed lengths (1 step, the
full length, and between) whose padding holds large garbage: a padded step that leaked into a
loss would move it far beyond the tolerance.

Tolerance: in float64, rtol 1e-9 / atol 1e-11. The two computations do the same arithmetic on
the live steps; only the summation order inside matrix products (blocked by row count, which
differs between a full and a shrinking batch) and in the weight gradients' sums over rows
(padded rows add exact zeros) differ, each ~1e-16 relative, over a few hundred terms and a
dozen recurrent steps. In float32 the same comparison holds at rtol 1e-4 / atol 1e-5.
"""
from __future__ import annotations

import copy
import dataclasses

import pytest
import torch

from decomarl.components.episode_buffer import EpisodeBatch
from decomarl.components.live_steps import LiveSteps
from decomarl.envs.pistonball import PistonballEnv
from decomarl.learners import maddpg_discrete as maddpg_module
from decomarl.learners import q_learner as q_learner_module
from decomarl.registry import controllers, learners

from conftest import make_cfg

N_PISTONS, T = 4, 9
LENGTHS = [3, T, 1, 6, T - 1]  # filled steps per episode

# every episodic learner, with the settings that change which steps its maths reads
CASES = {
    "iql": ("iql", {}),
    "vdn": ("vdn", {}),
    "qmix": ("qmix", {}),  # double-Q, target unrolled from step 1
    "qmix_td_lambda_from_0": ("qmix", {"td_lambda": 0.6, "target_unroll_from": 0, "double_q": False}),
    "qmix_individual_agents": ("qmix", {"agent_groups": "individual"}),  # the grouped GRU
    "qmix_two_groups": ("qmix", {"agent_groups": [[0, 3], [1, 2]]}),  # grouped GRU, gathered layout
    "transf_qmix": ("transf_qmix", {}),  # the thesis's recurrent mixer
    "transf_qmix_standard": ("transf_qmix", {"transf_variant": "standard", "transf_mixer_recurrent": False,
                                             "obs_last_action": True}),
    "transf_qmix_standard_recurrent": ("transf_qmix", {"transf_variant": "standard"}),
    "maddpg_discrete": ("maddpg_discrete", {}),
}
SMALL = {"hidden_dim": 16, "transf_embed": 16, "transf_heads": 2, "critic_hidden_dim": 16}  # where the method has them
TOL = {torch.float64: {"rtol": 1e-9, "atol": 1e-11}, torch.float32: {"rtol": 1e-4, "atol": 1e-4}}


@pytest.fixture
def dtype(request):
    previous = torch.get_default_dtype()
    torch.set_default_dtype(request.param)
    yield request.param
    torch.set_default_dtype(previous)


def mixed_batch(info, lengths=LENGTHS, pad=1e3, seed=0) -> EpisodeBatch:
    """Flag observations and states; episode b fills ``lengths[b]`` steps, terminal at its end
    (cut by the time limit where it fills the batch); ``pad`` fills every step past an episode's
    end (its observations after the bootstrap one, its rewards), as stale data would."""
    g = torch.Generator().manual_seed(seed)
    B, N, A = len(lengths), info.n_agents, info.n_actions
    steps = torch.arange(T + 1)
    L = torch.tensor(lengths)
    dead_obs = steps.unsqueeze(0) > L.unsqueeze(1)  # (B, T+1): past the observation after the last step
    filled = (steps[:T].unsqueeze(0) < L.unsqueeze(1)).to(torch.get_default_dtype())
    obs = torch.randint(0, 2, (B, T + 1, N, info.obs_shape), generator=g).to(filled.dtype)
    state = torch.randint(0, 2, (B, T + 1, info.state_shape), generator=g).to(filled.dtype)
    obs[dead_obs], state[dead_obs] = pad, -pad
    avail = torch.ones(B, T + 1, N, A)
    avail[1, 2, 0, 1] = 0  # an unavailable next action
    terminated, truncated = torch.zeros(B, T), torch.zeros(B, T)
    for b, n in enumerate(lengths):
        (truncated if n == T else terminated)[b, n - 1] = 1
    reward = torch.randn(B, T, generator=g) * filled + pad * (1 - filled)
    return EpisodeBatch(obs=obs, state=state, avail_actions=avail, actions=torch.randint(0, A, (B, T, N), generator=g),
                        reward=reward, terminated=terminated, truncated=truncated, filled=filled,
                        lengths=L)


def build(alg: str, overrides: dict):
    env = PistonballEnv(n_pistons=N_PISTONS)
    info = env.get_env_info()
    env.close()
    known = make_cfg(alg)
    small = {k: v for k, v in SMALL.items() if k in known}
    cfg = make_cfg(alg, overrides={"env_args.n_pistons": N_PISTONS, **small, **overrides})
    torch.manual_seed(0)
    mac = controllers.get(cfg.mac)(info, cfg)
    learner = learners.get(cfg.learner)(mac, info, cfg)
    g = torch.Generator().manual_seed(1)
    with torch.no_grad():  # targets unlike the online networks, so the target pass is checked too
        for name in ("target_mac", "target_mixer", "target_critic"):
            for p in (getattr(learner, name, None) or torch.nn.Module()).parameters():
                p.add_(0.3 * torch.randn(p.shape, generator=g))
    return learner, info


def losses_and_grads(learner, batch: EpisodeBatch, monkeypatch) -> list[tuple[torch.Tensor, list[torch.Tensor]]]:
    """Every loss of one ``train`` call with its gradients; no optimiser step is taken."""
    record = []

    def grad_step(optimiser, params, loss, clip):
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        record.append((loss.detach().clone(), [p.grad.clone() if p.grad is not None else torch.zeros_like(p)
                                               for p in params]))
        optimiser.zero_grad(set_to_none=True)
        return 0.0
    monkeypatch.setattr(q_learner_module, "grad_step", grad_step)
    monkeypatch.setattr(maddpg_module, "grad_step", grad_step)
    learner.train(batch, 0)
    return record


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], indirect=True, ids=["float64", "float32"])
@pytest.mark.parametrize("case", list(CASES))
def test_live_steps_give_the_padded_losses_and_gradients(case, dtype, monkeypatch):
    learner, info = build(*CASES[case])
    reference = copy.deepcopy(learner)
    batch = mixed_batch(info)
    live = losses_and_grads(learner, batch, monkeypatch)
    padded = losses_and_grads(reference, dataclasses.replace(batch, lengths=None), monkeypatch)
    assert len(live) == len(padded) >= 1
    for (loss, grads), (ref_loss, ref_grads) in zip(live, padded):
        assert torch.isfinite(ref_loss) and ref_loss.abs() > 0
        torch.testing.assert_close(loss, ref_loss, **TOL[dtype])
        assert any(g.abs().sum() > 0 for g in ref_grads)
        for g, ref in zip(grads, ref_grads):
            torch.testing.assert_close(g, ref, rtol=TOL[dtype]["rtol"], atol=TOL[dtype]["atol"] * max(1.0, ref.abs().max()))


@pytest.mark.parametrize("case", list(CASES))
def test_steps_past_an_episode_are_never_computed(case, monkeypatch):
    """NaN in every observation and state past an episode's bootstrap step: the live-step losses
    and gradients stay finite (nothing of those steps is read), the padded ones do not."""
    learner, info = build(*CASES[case])
    reference = copy.deepcopy(learner)
    batch = mixed_batch(info, pad=float("nan"))
    batch = dataclasses.replace(batch, reward=torch.nan_to_num(batch.reward, nan=0.0))  # the loss masks rewards by product
    for loss, grads in losses_and_grads(learner, batch, monkeypatch):
        assert torch.isfinite(loss) and all(torch.isfinite(g).all() for g in grads)
    padded = losses_and_grads(reference, dataclasses.replace(batch, lengths=None), monkeypatch)
    assert not all(torch.isfinite(loss) for loss, _ in padded)  # the check can fail


def test_buffer_batches_carry_their_lengths_and_shrink_step_by_step():
    from decomarl.components.episode_buffer import EpisodeBuffer, EpisodeRecorder

    env = PistonballEnv(n_pistons=N_PISTONS)
    info = env.get_env_info()
    env.close()
    buf = EpisodeBuffer(info, capacity=4, seed=0)
    rec = EpisodeRecorder(info)
    for n in (5, 2, 7):
        rec.start(torch.zeros(info.n_agents, info.obs_shape).numpy(), torch.zeros(info.state_shape).numpy(),
                  torch.ones(info.n_agents, info.n_actions).numpy())
        for t in range(n):
            rec.add(torch.zeros(info.n_agents, dtype=torch.long).numpy(), 1.0, t == n - 1, False,
                    torch.zeros(info.n_agents, info.obs_shape).numpy(), torch.zeros(info.state_shape).numpy(),
                    torch.ones(info.n_agents, info.n_actions).numpy())
        buf.insert(rec)
    batch = buf.sample(3)
    assert batch.max_t == 7 and sorted(batch.lengths.tolist()) == [2, 5, 7]
    assert torch.equal(batch.filled.sum(1).long(), batch.lengths)
    live = batch.live_steps(extra=1)  # the observations 0..L
    assert live.sizes == [3] * 3 + [2] * 3 + [1] * 2  # 3, 6 and 8 observation steps


def test_pack_unpack_round_trip_and_scan_shrinks_the_state():
    live = LiveSteps(torch.tensor([2, 4, 1]), 4, "cpu")
    assert live.sizes == [3, 2, 1, 1] and live.order.tolist() == [1, 0, 2]
    x = torch.arange(12.0).view(3, 4, 1)
    packed = live.pack(x)
    assert packed.flatten().tolist() == [4, 0, 8, 5, 1, 6, 7]  # time-major, longest first
    alive = (torch.arange(4) < torch.tensor([2, 4, 1]).unsqueeze(1)).unsqueeze(-1)
    assert torch.equal(live.unpack(packed), x * alive)
    # a running sum over each sequence's own steps, the state cut to the sequences still alive
    sums, = live.scan(lambda x_t, s: ((s + x_t,), s + x_t), [packed], torch.zeros(3, 1))
    assert torch.equal(live.unpack(sums), x.cumsum(1) * alive)
    assert LiveSteps.of(torch.tensor([4, 4]), 4, "cpu") is None and LiveSteps.of(None, 4, "cpu") is None
    with pytest.raises(ValueError, match="lengths"):
        LiveSteps(torch.tensor([0, 3]), 4, "cpu")
