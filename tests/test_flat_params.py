"""Flat parameter buffers (``FlatParameters``): the actor-critic learners keep every network's
parameters in one buffer so that Adam, the clip and the Polyak update run as one op each.

They must change nothing in the maths: gradients land in the buffer, the clip is torch's, the
Polyak update covers every parameter, an update equals the per-tensor Adam update, and a
checkpoint (also one saved per tensor, before flat buffers) resumes exactly.
"""
from __future__ import annotations

import copy

import pytest
import torch
import torch.nn as nn

from decomarl.learners.fast import FlatParameters

from test_continuous_maths import build, make_batch

METHODS = {"jad3": ("jad3", {}), "jad3_joint": ("jad3", {"actor_update": "joint"}), "facmac": ("facmac", {}),
           "iql_continuous": ("iql_continuous", {}), "maddpg": ("maddpg", {})}


def nets() -> tuple[nn.Module, nn.Module]:
    torch.manual_seed(0)
    return nn.Sequential(nn.Linear(3, 4), nn.ReLU(), nn.Linear(4, 2)), nn.Linear(2, 1)


def test_leaves_are_views_of_the_buffer_and_gradients_land_in_it():
    a, b = nets()
    ref_a, ref_b = copy.deepcopy(a), copy.deepcopy(b)
    flat = FlatParameters([a, None, b])
    assert flat.flat.numel() == sum(p.numel() for m in (a, b) for p in m.parameters())
    x = torch.randn(5, 3)
    torch.testing.assert_close(b(a(x)), ref_b(ref_a(x)))  # same values after the move
    flat.zero_grad()
    b(a(x)).pow(2).sum().backward()
    ref_b(ref_a(x)).pow(2).sum().backward()
    assert flat.grads_linked()
    want = torch.cat([p.grad.reshape(-1) for m in (ref_a, ref_b) for p in m.parameters()])
    torch.testing.assert_close(flat.flat.grad, want)
    with torch.no_grad():
        flat.flat.zero_()
    assert all(torch.count_nonzero(p) == 0 for m in (a, b) for p in m.parameters())  # storage is shared


def test_set_to_none_unlinks_a_gradient_and_is_detected():
    a, b = nets()
    flat = FlatParameters([a, b])
    a.zero_grad(set_to_none=True)
    assert not flat.grads_linked()


@pytest.mark.parametrize("max_norm", [1e3, 0.5])
def test_clip_equals_torch_clip_grad_norm(max_norm):
    a, b = nets()
    ref_a, ref_b = copy.deepcopy(a), copy.deepcopy(b)
    flat = FlatParameters([a, b])
    x = torch.randn(5, 3)
    flat.zero_grad()
    (b(a(x)) * 3).sum().backward()
    (ref_b(ref_a(x)) * 3).sum().backward()
    ref_params = [p for m in (ref_a, ref_b) for p in m.parameters()]
    want_norm = torch.nn.utils.clip_grad_norm_(ref_params, max_norm)
    norm = flat.clip_grad_norm_(max_norm)
    torch.testing.assert_close(norm, want_norm)
    torch.testing.assert_close(flat.flat.grad, torch.cat([p.grad.reshape(-1) for p in ref_params]))
    if max_norm < want_norm:  # clipped to max_norm
        assert float(flat.flat.grad.norm()) == pytest.approx(max_norm, rel=1e-5)


def test_polyak_update_covers_every_parameter():
    online, target = nets(), nets()
    for p in (q for m in target for q in m.parameters()):
        nn.init.constant_(p, 2.0)
    f_online, f_target = FlatParameters(online), FlatParameters(target, grads=False)
    want = [0.75 * 2.0 + 0.25 * p.detach() for m in online for p in m.parameters()]
    f_target.lerp_towards(f_online, 0.25)
    got = [p.detach() for m in target for p in m.parameters()]
    for g, w in zip(got, want):
        torch.testing.assert_close(g, w)


@pytest.mark.parametrize("name", METHODS)
def test_learner_update_equals_per_tensor_adam_update(name):
    """One critic + actor update of the learner against the same nets stepped by a plain
    per-tensor Adam with torch's clip: the flat buffers change nothing in the maths."""
    alg, over = METHODS[name]
    cfg, mac, learner = build(alg, {"critic_grad_norm_clip": 0.5, **over})  # small clip: clipping is active
    ref_critic = [p.detach().clone() for p in learner.critic_params]
    ref_actor = [p.detach().clone() for p in learner.actor_params]
    batch = make_batch(seed=3)
    # the reference: the same update done by hand with per-tensor parameters
    _, ref_mac, ref = build(alg, {"critic_grad_norm_clip": 0.5, **over})
    for group, values in ((ref.critic_params, ref_critic), (ref.actor_params, ref_actor)):
        for p, v in zip(group, values):
            assert torch.equal(p, v)  # same seed, same initial weights
    stats = learner.train(batch, 0)
    assert learner.actor_weights.grads_linked() and learner.critic_weights.grads_linked()
    assert stats["critic_grad_norm"] > 0.5
    # per-tensor reference: fresh nn.Parameters (not views) and torch's Adam and clip
    critic_opt = torch.optim.Adam(ref.critic_params, lr=cfg.critic_lr, eps=ref.critic_optimiser.param_groups[0]["eps"])
    actor_opt = torch.optim.Adam(ref.actor_params, lr=cfg.actor_lr, eps=ref.actor_optimiser.param_groups[0]["eps"])
    for weights, opt, clip in ((ref.critic_weights, critic_opt, cfg.critic_grad_norm_clip),
                               (ref.actor_weights, actor_opt, cfg.actor_grad_norm_clip)):
        def step(loss, only_these=False, weights=weights, opt=opt, clip=clip):
            opt.zero_grad(set_to_none=True)
            loss.backward(inputs=weights.leaves if only_these else None)
            norm = torch.nn.utils.clip_grad_norm_(weights.leaves, clip)
            opt.step()
            return float(norm)
        weights.grad_step = lambda optimiser, loss, clip, only_these=False, parts=None, step=step: step(loss, only_these)
    ref_stats = ref.train(batch, 0)
    assert stats["critic_grad_norm"] == pytest.approx(ref_stats["critic_grad_norm"], rel=1e-5)
    for p, q in zip(learner.critic_params + learner.actor_params, ref.critic_params + ref.actor_params):
        torch.testing.assert_close(p, q, atol=1e-6, rtol=1e-5)


def _train_both(a, b, seeds):
    for s in seeds:
        for learner in (a, b):
            if hasattr(learner, "generator"):
                learner.generator.manual_seed(s)
        sa, sb = a.train(make_batch(seed=s), 0), b.train(make_batch(seed=s), 0)
        assert sa == sb


@pytest.mark.parametrize("name", ["jad3", "maddpg"])
def test_checkpoint_round_trip_resumes_exactly(name):
    alg, over = METHODS[name]
    _, _, a = build(alg, over)
    for s in (1, 2, 3):
        a.train(make_batch(seed=s), 0)
    _, _, b = build(alg, over, seed=9)  # other initial weights, to be overwritten
    b.load_state_dict(copy.deepcopy(a.state_dict()))
    assert b.actor_weights.grads_linked() and b.critic_weights.grads_linked()
    _train_both(a, b, [4, 5])
    for p, q in zip(a.critic_params + a.actor_params, b.critic_params + b.actor_params):
        assert torch.equal(p, q)


def _per_tensor_state(opt_state: dict, weights: FlatParameters) -> dict:
    """The flat Adam state split back into one entry per parameter tensor: the layout that
    checkpoints saved before flat buffers have."""
    state = opt_state["state"][0]
    sizes = [p.numel() for p in weights.leaves]
    parts = {k: (v.split(sizes) if v.dim() else None) for k, v in state.items()}
    per = {i: {k: (v.clone() if parts[k] is None else parts[k][i].view_as(weights.leaves[i]).clone())
               for k, v in state.items()} for i in range(len(sizes))}
    group = {**opt_state["param_groups"][0], "params": list(range(len(sizes)))}
    return {"state": per, "param_groups": [group]}


def test_checkpoint_saved_per_tensor_loads_into_flat_buffers():
    _, _, a = build("jad3")
    for s in (1, 2):
        a.train(make_batch(seed=s), 0)
    old = copy.deepcopy(a.state_dict())
    old["actor_optimiser"] = _per_tensor_state(old["actor_optimiser"], a.actor_weights)
    old["critic_optimiser"] = _per_tensor_state(old["critic_optimiser"], a.critic_weights)
    assert len(old["critic_optimiser"]["state"]) == len(a.critic_params) > 1
    _, _, b = build("jad3", seed=9)
    b.load_state_dict(old)
    torch.testing.assert_close(b.critic_optimiser.state_dict()["state"][0]["exp_avg_sq"],
                               a.critic_optimiser.state_dict()["state"][0]["exp_avg_sq"])
    _train_both(a, b, [3])
    for p, q in zip(a.critic_params, b.critic_params):
        assert torch.equal(p, q)


def test_optimiser_state_for_another_network_is_refused():
    _, _, a = build("jad3")
    a.train(make_batch(seed=1), 0)
    sd = _per_tensor_state(a.state_dict()["critic_optimiser"], a.critic_weights)
    _, _, other = build("jad3", {"mixer": "", "actor_update": "individual"})
    with pytest.raises(ValueError, match="parameter tensors"):
        other.critic_weights.optimiser_state(sd)


def test_per_tensor_state_saved_before_any_step_loads():
    _, _, a = build("jad3")
    old = copy.deepcopy(a.state_dict())  # no update yet: empty Adam state
    for k, w in (("actor_optimiser", a.actor_weights), ("critic_optimiser", a.critic_weights)):
        old[k]["param_groups"][0]["params"] = list(range(len(w.leaves)))
    _, _, b = build("jad3", seed=9)
    b.load_state_dict(old)
    _train_both(a, b, [1])
    for p, q in zip(a.critic_params, b.critic_params):
        assert torch.equal(p, q)
