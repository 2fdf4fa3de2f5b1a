"""``compile: true``: the critic and actor losses run as ``torch.compile`` graphs.

A compiled update must be the eager update: over several updates (so a graph that captured a
weight as a constant, or missed an in-place Adam step, would drift) every online and target
parameter and every logged number match the eager learner's. And the graphs are compiled once:
a new t_env (σ_target,t changes) or a new batch must not recompile them. (Parameters are graph
inputs, so a second learner of the same shapes may reuse a graph: no new one is then counted.)
"""
from __future__ import annotations

import pytest
import torch
from torch._dynamo.utils import counters

from decomarl.envs.base import EnvInfo

from test_continuous_maths import INFO3, build, flat_state, make_batch

INFO_TD3 = EnvInfo(1, 3, 3, 10, "continuous", 3, (-1.0,) * 3, (1.0,) * 3)
CASES = {
    "jad3": ("jad3", {}, INFO3),
    "jad3_joint_delay2": ("jad3", {"actor_update": "joint", "policy_delay": 2}, INFO3),
    "jad3_irregular_groups": ("jad3", {"critic_groups": [[0], [1, 2]], "actor_groups": [[0], [1, 2]]}, INFO3),
    "facmac": ("facmac", {}, INFO3),
    "iql_continuous": ("iql_continuous", {}, INFO3),
    "maddpg": ("maddpg", {}, INFO3),
    "td3": ("td3", {"policy_delay": 2}, INFO_TD3),
}
SMALL = {"actor_hidden_dim": 16, "critic_hidden_dim": 16, "actor_preact_reg": 0.01}


@pytest.mark.parametrize("name", list(CASES))
def test_compiled_updates_equal_eager_updates_and_compile_once(name):
    alg, over, info = CASES[name]
    _, _, eager = build(alg, {**SMALL, **over, "compile": False}, info=info)
    _, _, comp = build(alg, {**SMALL, **over, "compile": True}, info=info)
    for a, b in zip(flat_state(eager), flat_state(comp)):
        assert torch.equal(a, b)  # same seed, same start
    for loss in (comp.critic_loss, comp.policy_loss):
        assert hasattr(loss, "graph"), "compile: true did not compile the losses"
    graphs = None
    for k in range(6):
        batch = make_batch(info, B=32, seed=k)
        se, sc = eager.train(batch, t_env=100 * k), comp.train(batch, t_env=100 * k)
        assert se.keys() == sc.keys()
        for key in se:
            assert sc[key] == pytest.approx(se[key], rel=1e-4, abs=1e-6), f"update {k}: {key}"
        for a, b in zip(flat_state(eager), flat_state(comp)):
            torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-6)
        if k == 1:  # both losses have run (policy_delay 2: the actor first steps at update 2)
            graphs = counters["stats"]["unique_graphs"]
    assert counters["stats"]["unique_graphs"] == graphs, "a new t_env or batch recompiled a loss"
    assert not torch.equal(flat_state(comp)[0], flat_state(build(alg, {**SMALL, **over}, info=info)[2])[0])  # it learned


def test_losses_run_eagerly_with_compile_false():
    _, _, eager = build("jad3", {"compile": False})
    before = counters["stats"]["unique_graphs"]
    eager.train(make_batch(seed=1), 0)
    assert counters["stats"]["unique_graphs"] == before
    assert eager.critic_loss.__func__ is type(eager).critic_loss
    assert not hasattr(eager.policy_loss, "graph")


def test_a_loss_that_cannot_compile_fails_with_one_line_naming_compile():
    """A graph break under ``fullgraph``: here noise drawn from a ``torch.Generator`` inside the
    loss, which a plugin might do (the shipped learners draw it outside)."""
    from decomarl.learners.facmac import FACMACLearner

    class BreakingLearner(FACMACLearner):
        def critic_loss(self, batch):
            loss, q = super().critic_loss(batch)
            return loss + 0 * torch.randn(1, generator=self.generator), q

    cfg, mac, _ = build("facmac", {"compile": True})
    learner = BreakingLearner(mac, INFO3, cfg)
    learner.generator = torch.Generator().manual_seed(0)
    with pytest.raises(RuntimeError, match=r"^compile: torch.compile of .*critic_loss failed .*compile=False") as e:
        learner.train(make_batch(seed=1), 0)
    assert "\n" not in str(e.value)
