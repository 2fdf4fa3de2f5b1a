"""Memory preflight: the buffer's and the networks' bytes, measured on the meta device, equal what
the run allocates; a run that cannot fit is refused in one line before anything is allocated; every
method × env config pair has a default buffer_size in its buffer's unit that fits."""
from __future__ import annotations

import os

import pytest
import torch

from decomarl.config.loader import ConfigError, available
from decomarl.training.memory_preflight import (available_memory, buffer_unit, check_memory, entry_bytes, network_bytes,
                                       tensor_bytes, _meta_learner)
from decomarl.registry import buffers, controllers, envs, learners
from decomarl.utils.memory import machine_memory
from decomarl.config.validate import _env_info

from conftest import make_cfg

SMALL_QMIX = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3", "batch_size=2",
              "test_nepisode=2", "use_tqdm=False", "use_tensorboard=False"]


@pytest.mark.parametrize("alg, env", [("qmix", "pistonball"), ("maddpg_discrete", "pistonball"),
                                      ("jad3", "pistonball_continuous"), ("facmac", "pistonball_continuous")])
def test_measured_bytes_equal_the_real_ones(alg, env):
    cfg = make_cfg(alg, env, {"env_args.n_pistons": 3})
    info = _env_info(cfg)
    mac, meta_learner = _meta_learner(cfg, info)
    real_mac = controllers.get(cfg.mac)(info, cfg)
    real = learners.get(cfg.learner)(real_mac, info, cfg)
    assert tensor_bytes(meta_learner.state_dict()) == tensor_bytes(real.state_dict())
    trained = sum(p.numel() * 4 for opt in vars(real).values() if isinstance(opt, torch.optim.Optimizer)
                  for g in opt.param_groups for p in g["params"])
    assert trained > 0 and network_bytes(meta_learner) == tensor_bytes(real.state_dict()) + 3 * trained
    buf = buffers.get(real.buffer)(info, 7, obs_dim=getattr(real_mac, "input_dim", None))
    assert 7 * entry_bytes(real.buffer, info, getattr(mac, "input_dim", None)) == \
        tensor_bytes({k: v for k, v in vars(buf).items() if isinstance(v, torch.Tensor)})


def test_available_memory_is_at_most_the_machine():
    have, where = available_memory(torch.device("cpu"))
    assert 0 < have <= machine_memory() and where


@pytest.mark.parametrize("update, needle", [
    ("hidden_dim=10000000", "decomarl: error: hidden_dim 10000000: the networks need "),
    ("buffer_size=100000000", "decomarl: error: buffer_size: 100,000,000 episodes (episode buffer, "),
])
def test_a_run_that_cannot_fit_is_refused_before_anything_is_allocated(update, needle, tmp_path, capsys, monkeypatch):
    from decomarl.main import main
    monkeypatch.chdir(tmp_path)
    rc = main(["main.py", *SMALL_QMIX, update, f"local_results_path={tmp_path / 'res'}"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith(needle), lines
    assert " available (MemAvailable)" in lines[0] or "cgroup" in lines[0], lines[0]
    assert os.listdir(tmp_path) == []


def test_check_memory_names_both_sizes(monkeypatch):
    import decomarl.training.memory_preflight as pf
    cfg = make_cfg("qmix", "pistonball", {"env_args.n_pistons": 3, "buffer_size": 5000})
    info = _env_info(cfg)
    per = entry_bytes("episode", info, None)
    monkeypatch.setattr(pf, "available_memory", lambda device: (per * 4000, "available (MemAvailable)"))
    with pytest.raises(ConfigError, match=r"^buffer_size: 5,000 episodes \(episode buffer, .* each\) need .*"
                                          r"available \(MemAvailable\)$"):
        check_memory(cfg, info)
    check_memory(make_cfg("qmix", "pistonball", {"env_args.n_pistons": 3, "buffer_size": 3000}), info)


def _pairs():
    for alg in available("algs"):
        for env in available("envs"):
            yield alg, env


@pytest.mark.parametrize("alg, env", list(_pairs()))
def test_every_method_on_every_env_config_has_a_buffer_in_its_unit_that_fits(alg, env):
    """The defaults of each pair that runs at all: an episode buffer holds at most 100,000 episodes
    (the generic adapters once gave QMIX 1,000,000 "transitions" as episodes: 237 GB), and the
    buffer and networks fit in 8 GiB."""
    cfg = make_cfg(alg, env)
    learner_cls = learners.get(cfg.learner)
    env_type = envs.get(cfg.env).action_type_for(cfg.get("env_args") or {})
    if getattr(learner_cls, "action_type", None) not in (None, env_type):
        pytest.skip(f"{alg} does not run on {env} (action type)")
    info = _env_info(cfg)
    mac, learner = _meta_learner(cfg, info)
    kind = learner.buffer
    size = int(cfg.buffer_size)
    if buffer_unit(kind) == "episodes":
        assert size <= 100_000, f"{alg} on {env}: buffer_size {size} episodes"
    total = size * entry_bytes(kind, info, getattr(mac, "input_dim", None)) + network_bytes(learner)
    assert total <= 8 * 2 ** 30, f"{alg} on {env}: {total / 2 ** 30:.1f} GiB"


@pytest.mark.parametrize("alg", ["qmix", "vdn", "iql", "maddpg_discrete"])
def test_episodic_methods_on_a_discrete_pettingzoo_env_get_episodes(alg):
    """QMIX through --env-config=pettingzoo on a discrete env: the generic adapter's YAML sets no
    buffer_size, so the method's own count of episodes applies (not 1,000,000 transitions read as
    episodes, which asked for hundreds of GB)."""
    cfg = make_cfg(alg, "pettingzoo", {"env_args.env": "pettingzoo.sisl.pursuit_v6"})
    info = _env_info(cfg)
    mac, learner = _meta_learner(cfg, info)
    assert buffer_unit(learner.buffer) == "episodes" and int(cfg.buffer_size) <= 100_000
    check_memory(cfg, info)
