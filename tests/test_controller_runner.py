"""The discrete controller and episode runner: the Q-values the learner recomputes from the
replay buffer equal the ones used to act, and the buffer records terminated vs truncated."""
from __future__ import annotations

import pytest
import torch

from conftest import make_cfg


def _setup(alg: str, **overrides):
    from decomarl.registry import buffers, controllers, runners
    cfg = make_cfg(alg, overrides={"env_args.n_pistons": 4, "hidden_dim": 16, "seed": 3, **overrides})
    torch.manual_seed(0)
    runner = runners.get(cfg.runner)(cfg)
    mac = controllers.get(cfg.mac)(runner.info, cfg)
    runner.setup(mac)
    buffer = buffers.get("episode")(runner.info, 4, seed=0)
    return cfg, runner, mac, buffer


def _first(x):
    return x[0] if isinstance(x, (tuple, list)) else x


@pytest.mark.parametrize("alg", ["qmix", "iql"])
@pytest.mark.parametrize("obs_agent_id", [False, True])
@pytest.mark.parametrize("groups", ["shared", [[0, 3], [1, 2]]])
def test_training_q_equals_acting_q(alg, obs_agent_id, groups, monkeypatch):
    cfg, runner, mac, buffer = _setup(alg, obs_agent_id=obs_agent_id, **{"agent_groups": groups,
                                                                           "env_args.max_cycles": 30})
    with torch.no_grad():  # break the zero-init symmetry a little so the check is sharp
        for p in mac.agent.parameters():
            p.add_(0.3 * torch.randn_like(p))
    seen = []
    real_forward = mac.agent.forward

    def spy(inputs, hidden):
        q, h = real_forward(inputs, hidden)
        seen.append(q.detach().clone())
        return q, h

    monkeypatch.setattr(mac.agent, "forward", spy)
    rec = _first(runner.run(test_mode=False))  # ε ≈ 1 at t_env 0: varied actions
    L = rec.length
    assert L == len(seen) and L > 1
    buffer.insert(rec)
    batch = buffer.sample(1)
    q_seq = mac.q_sequence(batch)  # (1, T+1, N, A)
    acting = torch.stack(seen, dim=1)  # (1, L, N, A)
    torch.testing.assert_close(q_seq[:, :L], acting, rtol=1e-5, atol=1e-5)
    runner.close()


def test_buffer_marks_time_limit_as_truncated():
    cfg, runner, mac, buffer = _setup("qmix", **{"env_args.max_cycles": 5})
    rec = _first(runner.run(test_mode=False))
    assert rec.length == 5
    assert rec.truncated[:5].tolist() == [0, 0, 0, 0, 1]
    assert rec.terminated[:5].tolist() == [0, 0, 0, 0, 0]
    buffer.insert(rec)
    batch = buffer.sample(1)
    assert batch.filled[0].tolist() == [1] * 5 and batch.max_t == 5
    assert batch.obs.shape[1] == 6  # the observation after the cut is kept for bootstrapping
    runner.close()


def test_buffer_marks_real_terminal_as_terminated():
    cfg, runner, mac, buffer = _setup("qmix", **{"env_args.n_pistons": 5})
    for _ in range(30):
        rec = _first(runner.run(test_mode=False))
        L = rec.length
        if L < runner.info.episode_limit:  # ended before the time limit: the ball reached the wall
            assert rec.terminated[L - 1] == 1 and rec.truncated[L - 1] == 0
            assert rec.terminated[:L - 1].sum() == 0
            break
    else:
        pytest.fail("no terminated episode in 30 random episodes")
    runner.close()


def test_test_episodes_are_greedy_and_reproducible():
    cfg, runner, mac, buffer = _setup("qmix", **{"test_nepisode": 3})
    a = runner.run_tests()
    runner.run(test_mode=False)  # training episodes in between do not change the test episodes
    b = runner.run_tests()
    assert a == b
    assert runner.t_env > 0
    runner.close()
