"""transfer_from: a run starts from the agent weights of a run with another number of agents.

Source runs are tiny (a few hundred env steps, a few updates) and written in-process; the runs
that load them go through the config check and the real Trainer, the CLI ones through
``decomarl.main.main`` (errors) or ``src/main.py`` (an evaluation).
"""
from __future__ import annotations

import os
import re

import pytest
import torch

from decomarl.errors import CheckpointError
from decomarl.main import main
from decomarl.registry import controllers, learners
from decomarl.training.trainer import Trainer, train_run
from decomarl.runners.make_env import make_env
from decomarl.training.checkpoint import load_checkpoint, run_meta
from decomarl.training.transfer import transfer_state

from conftest import RecordingLogger, assert_completed, make_cfg, read_metrics, run_main, sacred_run_dirs

QMIX = ["--config=qmix", "--env-config=pistonball"]
SMALL = {"use_tqdm": False, "use_tensorboard": False, "test_nepisode": 2}
W1 = "hyper_w1.layers.0.weight"  # the QMIX mixer's first hypernetwork layer: (copies, state size, ...)
# a few updates from the second episode on; the same fixed test episodes in every run
QMIX_SMALL = {**SMALL, "batch_size": 2, "buffer_size": 10, "epsilon_anneal_time": 300, "learning_starts": 0,
              "test_seed": 1000000, "test_seeding": "each"}


def _train_source(run_dir: str, alg: str, env: str, **overrides) -> dict:
    """A tiny training run that writes its checkpoint into ``run_dir``; its result."""
    os.makedirs(run_dir)
    return train_run(make_cfg(alg, env, overrides), RecordingLogger(), run_dir)


def _learner(alg: str, env: str, **overrides):
    """A freshly built learner of this config, with the config and the env's EnvInfo."""
    cfg = make_cfg(alg, env, overrides)
    env_ = make_env(cfg)
    info = env_.get_env_info()
    env_.close()
    return learners.get(cfg.learner)(controllers.get(cfg.mac)(info, cfg), info, cfg), cfg, info


def _evaluate_in_process(alg: str, env: str, **overrides) -> tuple[Trainer, dict]:
    """An Trainer with ``evaluate=True`` (transfer, then the test episodes, no training)."""
    exp = Trainer(make_cfg(alg, env, {**overrides, "evaluate": True}), RecordingLogger(), None)
    try:
        return exp, exp.train()
    finally:
        exp.close()


def _assert_same(module: torch.nn.Module, saved: dict, what: str) -> None:
    state = module.state_dict()
    assert state.keys() == saved.keys(), what
    for k, v in state.items():
        assert torch.equal(v, saved[k]), f"{what}.{k} differs from the checkpoint"


def _main_error(args: list[str], tmp_path, capsys, monkeypatch) -> str:
    """``main`` with a config the check refuses: exit 2, one line, no run dir; the line."""
    work = tmp_path / "cwd"
    work.mkdir(exist_ok=True)
    monkeypatch.chdir(work)
    rc = main(["main.py", *args, f"local_results_path={work / 'res'}"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert os.listdir(work) == []
    return err


@pytest.fixture(scope="module")
def qmix5(tmp_path_factory) -> tuple[str, dict]:
    """A 5-piston QMIX run (300 env steps, a few updates): its run dir and final test stats."""
    run_dir = str(tmp_path_factory.mktemp("qmix5") / "run")
    result = _train_source(run_dir, "qmix", "pistonball", **QMIX_SMALL, **{"env_args.n_pistons": 5, "t_max": 300})
    return run_dir, result


def test_qmix_5_to_8_loads_the_agent_weights_and_nothing_else(qmix5):
    src, _ = qmix5
    _, ckpt = load_checkpoint(src)
    assert ckpt["n_updates"] > 0 and ckpt["meta"]["n_agents"] == 5
    saved = ckpt["learner"]
    over = {**QMIX_SMALL, "env_args.n_pistons": 8, "seed": 1, "epsilon_anneal_time": 30000}
    exp, stats = _evaluate_in_process("qmix", "pistonball", **over, transfer_from=src)
    learner = exp.learner
    _assert_same(learner.mac, saved["mac"], "mac")
    _assert_same(learner.target_mac, saved["mac"], "target_mac")  # transfer_targets online: a copy of the online net
    assert any(not torch.equal(saved["mac"][k], saved["target_mac"][k]) for k in saved["mac"])  # trained online net
    own, _ = _evaluate_in_process("qmix", "pistonball", **over, transfer_from=src, transfer_targets="source")
    _assert_same(own.learner.target_mac, saved["target_mac"], "target_mac")  # the source's own target

    fresh = Trainer(make_cfg("qmix", "pistonball", over), RecordingLogger(), None)  # same seed, no transfer
    try:
        assert not torch.equal(fresh.learner.mac.agent.fc1.weight, learner.mac.agent.fc1.weight)
        _assert_same(learner.mixer, fresh.learner.mixer.state_dict(), "mixer")  # freshly initialised
        _assert_same(learner.target_mixer, fresh.learner.target_mixer.state_dict(), "target_mixer")
    finally:
        fresh.close()
    for k, v in learner.mixer.state_dict().items():
        assert v.shape != saved["mixer"][k].shape or not torch.equal(v, saved["mixer"][k]), k
    assert saved["mixer"][W1].shape[1] == 5 and learner.mixer.state_dict()[W1].shape[1] == 8  # reads the state

    assert learner.optimiser.state_dict()["state"] == {} and learner.n_updates == 0  # fresh optimiser
    assert exp.runner.t_env == 0 and exp.runner.episodes == 0 and exp.n_updates == 0
    assert exp.mac.exploration(exp.runner.t_env)["epsilon"] == 1.0  # ε from its start (the source ended at 0.05)
    assert exp.logger.recent["test_return_mean"] == [(0, stats["test_return_mean"])]  # tested at t_env 0


def test_same_count_transfer_evaluates_the_source_policy(qmix5):
    """The greedy policy is the agent network alone: 5 -> 5 reproduces the source's final test."""
    src, result = qmix5
    over = {**QMIX_SMALL, "env_args.n_pistons": 5, "seed": 1}
    _, stats = _evaluate_in_process("qmix", "pistonball", **over, transfer_from=src)
    _, untrained = _evaluate_in_process("qmix", "pistonball", **over)  # this seed's own initial weights
    assert untrained["test_return_mean"] != result["test_return_mean"]  # so the comparison below can fail
    assert stats["test_return_mean"] == result["test_return_mean"]
    assert stats["test_ep_length_mean"] == result["test_ep_length_mean"]


def test_evaluate_with_transfer_runs_only_test_episodes(qmix5, tmp_path):
    src, _ = qmix5
    res = tmp_path / "res"
    proc = run_main([*QMIX, "with", "env_args.n_pistons=8", f"transfer_from={src}", "evaluate=True",
                     "test_nepisode=2", "use_tqdm=False", "use_tensorboard=False", f"local_results_path={res}"],
                    str(tmp_path))
    (run_dir,) = sacred_run_dirs(str(res))
    assert_completed(proc, run_dir)
    metrics = read_metrics(run_dir)
    assert metrics["test_return_mean"]["steps"] == [0] and metrics["test_ep_length_mean"]["steps"] == [0]
    assert not {"return_mean", "loss", "epsilon", "episode"} & metrics.keys()  # no training round, no log window
    assert not os.path.exists(os.path.join(run_dir, "models"))
    assert f"transferred mac, target_mac from {src}" in proc.stderr and "5 agents -> 8" in proc.stderr


def test_jad3_3_to_5_continuous_loads_actor_and_critic(tmp_path):
    src = str(tmp_path / "jad3")
    _train_source(src, "jad3", "pistonball_continuous", **SMALL, batch_size=32, learning_starts=0, start_steps=0,
                  **{"env_args.n_pistons": 3, "t_max": 120, "env_args.max_cycles": 40})
    _, ckpt = load_checkpoint(src)
    assert ckpt["n_updates"] > 0
    saved = ckpt["learner"]
    exp, _ = _evaluate_in_process("jad3", "pistonball_continuous", **SMALL, batch_size=32, seed=1,
                                  transfer_from=src, **{"env_args.n_pistons": 5, "env_args.max_cycles": 40})
    learner = exp.learner
    for name in ("mac", "target_mac", "critic", "target_critic"):
        _assert_same(getattr(learner, name), saved[name.removeprefix("target_")], name)
    assert saved["mixer"][W1].shape[1] == 3 and learner.mixer.state_dict()[W1].shape[1] == 5
    assert learner.actor_optimiser.state_dict()["state"] == {} and learner.critic_optimiser.state_dict()["state"] == {}
    assert learner.n_updates == learner.n_critic_updates == 0 and exp.runner.t_env == 0
    assert exp.mac.exploration(exp.runner.t_env)["sigma"] == exp.cfg.sigma_start
    # the loaded values live in the flat buffers the optimisers and the Polyak update step
    assert torch.equal(learner.actor_weights.flat.detach(),
                       torch.cat([p.detach().reshape(-1) for p in learner.mac.parameters()]))


def test_one_shared_group_maps_onto_groups_and_other_counts_are_refused():
    shared, cfg3, info3 = _learner("jad3", "pistonball_continuous", **{"env_args.n_pistons": 3})
    ckpt = {"meta": run_meta(cfg3, info3), "learner": shared.state_dict(), "t_env": 0}
    grouped, cfg5, info5 = _learner("jad3", "pistonball_continuous", actor_groups=[[0], [1, 2, 3, 4]],
                                    critic_groups="individual", **{"env_args.n_pistons": 5})
    plan = transfer_state("src", ckpt, grouped, cfg5, info5)
    actor, critic = shared.mac.actor.fc1.weight, shared.critic.fc1.weight  # (1, in, h), (2 copies, in, h)
    assert plan["mac"]["actor.fc1.weight"].shape == (2, *actor.shape[1:])
    assert all(torch.equal(plan["mac"]["actor.fc1.weight"][g], actor[0]) for g in range(2))
    got = plan["critic"]["fc1.weight"]  # virtual group k·5 + a: copy k of agent a
    assert got.shape == (10, *critic.shape[1:])
    assert all(torch.equal(got[k * 5 + a], critic[k]) for k in range(2) for a in range(5))

    ckpt5 = {"meta": run_meta(cfg5, info5), "learner": grouped.state_dict(), "t_env": 0}
    individual, cfg4, info4 = _learner("jad3", "pistonball_continuous", actor_groups="individual",
                                       **{"env_args.n_pistons": 4})
    with pytest.raises(CheckpointError, match=r"^actor_groups: src has 2 weight groups at mac\.actor\.fc1\.weight, "
                                              r"this run 4"):
        transfer_state("src", ckpt5, individual, cfg4, info4)


def test_obs_agent_id_is_one_line_naming_the_key(qmix5, tmp_path, capsys, monkeypatch):
    src, _ = qmix5
    err = _main_error([*QMIX, "with", "env_args.n_pistons=8", f"transfer_from={src}", "obs_agent_id=True"],
                      tmp_path, capsys, monkeypatch)
    assert err.startswith("decomarl: error: obs_agent_id:") and "5 agents" in err and "8 here" in err, err


def test_another_observation_size_is_one_line_naming_the_tensor(tmp_path, capsys, monkeypatch):
    """TD3's single-agent view observes the global state, one entry per piston: 3 -> 5 changes it."""
    src = str(tmp_path / "td3")
    _train_source(src, "td3", "pistonball_continuous", **SMALL, **{"env_args.n_pistons": 3, "t_max": 20,
                                                                    "env_args.max_cycles": 20})
    err = _main_error(["--config=td3", "--env-config=pistonball_continuous", "with", "env_args.n_pistons=5",
                       f"transfer_from={src}"], tmp_path, capsys, monkeypatch)
    assert re.search(r"transfer_from: .*: shape mismatch at mac\.actor\.fc1\.weight: \(1, 3, \d+\) in the "
                     r"checkpoint, \(1, 5, \d+\) here", err), err  # (groups, state size, hidden units)
    assert "target_mac.actor.fc1.weight" in err, err


@pytest.mark.parametrize("args, needles", [
    (["--config=jad3", "--env-config=pistonball_continuous", "with", "env_args.n_pistons=8"],
     ["transfer_from:", "learner 'q_learner'", "'jad3'"]),  # another method family
    (["--config=dqn", "--env-config=pistonball", "with", "env_args.n_pistons=3"],
     ["transfer_from: learner 'dqn'", "DQNLearner.transferable is empty"]),
    ([*QMIX, "with", "env_args.n_pistons=8", "hidden_dim=32"], ["shape mismatch at mac.agent.fc1.weight"]),
    ([*QMIX, "with", "env_args.n_pistons=8", "checkpoint_path=SRC"], ["transfer_from:", "checkpoint_path"]),
    ([*QMIX, "with", "env_args.n_pistons=8", "resume=SRC"], ["resume:", "transfer_from"]),
])
def test_refusals_are_one_line(args, needles, qmix5, tmp_path, capsys, monkeypatch):
    src, _ = qmix5
    args = [a.replace("SRC", src) for a in args]
    err = _main_error([*args, f"transfer_from={src}"], tmp_path, capsys, monkeypatch)
    assert all(n in err for n in needles), err


def test_evaluate_needs_checkpoint_path_or_transfer_from(tmp_path, capsys, monkeypatch):
    err = _main_error([*QMIX, "with", "evaluate=True"], tmp_path, capsys, monkeypatch)
    assert "evaluate" in err and "checkpoint_path" in err and "transfer_from" in err, err


def test_missing_source_names_the_key(tmp_path, capsys, monkeypatch):
    err = _main_error([*QMIX, "with", "transfer_from=/nonexistent/run"], tmp_path, capsys, monkeypatch)
    assert "transfer_from=/nonexistent/run" in err, err
