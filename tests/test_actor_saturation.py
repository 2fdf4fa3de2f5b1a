"""Actor saturation: the logged fraction of actions in tanh's flat zone, the zero actor gradient
it causes, and the optional pre-tanh penalty ``actor_preact_reg`` that restores a gradient."""
from __future__ import annotations

import pytest
import torch

from decomarl.learners.actor_critic import SATURATED_Z, saturated_fraction

from test_continuous_maths import ACTOR_LEARNERS, TableCritic, build, make_batch


def test_saturated_fraction_counts_entries_past_tanh_0999():
    assert SATURATED_Z == pytest.approx(3.8002, abs=1e-3)
    z = torch.tensor([[0.0, 3.7], [3.9, -10.0]])
    assert saturated_fraction(z) == 0.5
    assert saturated_fraction(torch.zeros(5)) == 0.0


def saturate(mac) -> None:
    """Set the actor's last layer so every pre-tanh output is z = 20, deep in the flat zone."""
    with torch.no_grad():
        mac.actor.fc3.weight.mul_(1e-3)
        mac.actor.fc3.bias.fill_(20.0)


@pytest.mark.parametrize("name", list(ACTOR_LEARNERS))
def test_saturated_actor_gets_exactly_zero_gradient_and_is_logged(name):
    alg, extra = ACTOR_LEARNERS[name]
    cfg, mac, learner = build(alg, extra)
    saturate(mac)
    stats = learner.train(make_batch(B=32, seed=3), 0)
    assert stats["actor_saturated"] == 1.0
    assert stats["actor_grad_norm"] == 0.0  # tanh'(z) == 0 in float32: the failure the thesis saw


@pytest.mark.parametrize("name", list(ACTOR_LEARNERS))
def test_preact_penalty_gives_a_saturated_actor_a_gradient_back_to_the_centre(name):
    alg, extra = ACTOR_LEARNERS[name]
    cfg, mac, learner = build(alg, {"actor_preact_reg": 1e-3, **extra})
    saturate(mac)
    batch = make_batch(B=32, seed=3)
    z_before = mac.policy(batch.obs)[1].detach()
    stats = learner.train(batch, 0)
    assert stats["actor_grad_norm"] > 0
    assert mac.policy(batch.obs)[1].detach().abs().mean() < z_before.abs().mean()


@pytest.mark.parametrize("lam", [0.0, 0.01])
def test_actor_loss_is_minus_mean_objective_plus_lambda_mean_z_squared(lam):
    cfg, mac, learner = build("jad3", {"actor_preact_reg": lam})
    objective = torch.tensor([1.0, 2.0, 3.0, 6.0])
    z = torch.tensor([[0.0, 2.0], [-4.0, 2.0]])
    assert learner.actor_loss(objective, z).item() == pytest.approx(-3.0 + lam * 6.0)


def test_preact_penalty_alone_pulls_z_towards_zero():
    """With a critic that ignores the action, the only actor gradient is the penalty's 2λz/n."""
    cfg, mac, learner = build("jad3", {"actor_preact_reg": 0.5})
    batch = make_batch(B=8, seed=4)
    learner.critic = TableCritic(torch.zeros(8, 2, 3))
    obj, z = learner.actor_objective(batch)
    loss = learner.actor_loss(obj, z)
    (g,) = torch.autograd.grad(loss, z)
    torch.testing.assert_close(g, 2 * 0.5 * z.detach() / z.numel())


def test_negative_preact_reg_is_a_config_error():
    from decomarl.config.loader import ConfigError, build_config
    with pytest.raises(ConfigError, match=r"^actor_preact_reg: must be in \[0, inf\)"):
        build_config("jad3", "pistonball_continuous", {"actor_preact_reg": -1.0})


def test_an_actor_without_preactivation_is_a_clear_error(monkeypatch):
    """A plugin actor with only ``forward`` is refused by name when the controller is built."""
    from decomarl.registry import agents

    class ForwardOnlyActor(torch.nn.Module):
        def __init__(self, input_dim, n_actions, groups, hidden_dim=64, low=(-1.0,), high=(1.0,)):
            super().__init__()
            self.fc = torch.nn.Linear(input_dim, n_actions)

        def forward(self, x):
            return torch.tanh(self.fc(x))

    monkeypatch.setitem(agents._items, "forward_only", ForwardOnlyActor)
    with pytest.raises(ValueError, match="actor: 'forward_only' must define preactivation"):
        build("jad3", {"actor": "forward_only"})
