"""TD(λ) returns on hand-made episodes: λ = 0 is one-step TD, λ = 1 the return, padding ignored."""
from __future__ import annotations

import torch

from decomarl.learners.targets import td_lambda_target, td_target

R = torch.tensor([[1.0, 2.0, 3.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
TERM = torch.tensor([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0]])  # episode 0 ends at t=2; episode 1 is cut at T
FILLED = torch.tensor([[1.0, 1.0, 1.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
V = torch.tensor([[10.0, 20.0, 30.0, 99.0], [5.0, 6.0, 7.0, 8.0]])  # V[:, t] = V(s_{t+1})
G = 0.9


def test_lambda_zero_is_one_step_td():
    torch.testing.assert_close(td_lambda_target(R, TERM, FILLED, V, G, 0.0), td_target(R, TERM, V, G))


def test_lambda_one_is_the_return_bootstrapped_at_the_cut():
    g = td_lambda_target(R, TERM, FILLED, V, G, 1.0)
    # episode 0 terminates: the plain discounted return, never V
    assert torch.allclose(g[0, :3], torch.tensor([1 + G * 2 + G * G * 3, 2 + G * 3, 3.0]))
    # episode 1 is cut after t=3: bootstrap from V(s_4) = 8
    want = [1 + G * (1 + G * (1 + G * (1 + G * 8))), 1 + G * (1 + G * (1 + G * 8)), 1 + G * (1 + G * 8), 1 + G * 8]
    assert torch.allclose(g[1], torch.tensor(want))


def test_intermediate_lambda_by_hand_and_padding_ignored():
    lam = 0.5
    g = td_lambda_target(R, TERM, FILLED, V, G, lam)
    g2 = 3.0
    g1 = 2 + G * ((1 - lam) * 20 + lam * g2)
    g0 = 1 + G * ((1 - lam) * 10 + lam * g1)
    assert torch.allclose(g[0, :3], torch.tensor([g0, g1, g2]))
    V2 = V.clone()
    V2[0, 3] = -1e6  # a padded step's value must not matter
    assert torch.equal(td_lambda_target(R, TERM, FILLED, V2, G, lam)[0, :3], g[0, :3])


def test_per_agent_values_broadcast():
    v = V.unsqueeze(-1).expand(2, 4, 3)
    g = td_lambda_target(R, TERM, FILLED, v, G, 0.7)
    assert g.shape == (2, 4, 3) and torch.equal(g[..., 0], g[..., 2])
    torch.testing.assert_close(g[..., 1], td_lambda_target(R, TERM, FILLED, V, G, 0.7))
