"""The ``device`` key: its errors, and that every tensor a run makes follows the run's device.

No GPU is needed for the second part. Each method trains a few hundred steps twice from the same
seed: once as usual and once with torch's default device set to ``meta`` after the components are
built. A tensor that the loop (collection, buffer, updates, tests) creates without naming its
device then lands on ``meta`` and the first op that mixes it with a real tensor raises; on a GPU
the same tensor would sit on the CPU beside CUDA tensors. Both runs must also end with the same
weights to the last bit. With a CUDA GPU, ``test_an_update_on_the_gpu_matches_the_cpu`` compares
one update of every method on the two devices.
"""
from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from conftest import ROOT, RecordingLogger, make_cfg

SMALL = {"t_max": 240, "test_nepisode": 2, "test_interval": 120, "log_interval": 120, "save_model": False,
         "use_tensorboard": False, "use_tqdm": False, "env_args.n_pistons": 3, "buffer_size": 64,
         "learning_starts": 0}
CASES = {  # name -> (alg, env, overrides): every learner, both runners, both buffers
    "qmix": ("qmix", "pistonball", {"batch_size": 2, "standardise_rewards": True}),
    "iql": ("iql", "pistonball", {"batch_size": 2, "hidden_dim": 16, "obs_agent_id": True, "obs_last_action": True}),
    "transf_qmix": ("transf_qmix", "pistonball", {"batch_size": 2, "td_lambda": 0.6}),
    "maddpg_discrete": ("maddpg_discrete", "pistonball", {"batch_size": 2}),
    "maddpg_discrete_eps": ("maddpg_discrete", "pistonball", {"batch_size": 2, "exploration": "epsilon",
                                                              "test_epsilon": 0.05}),
    "dqn": ("dqn", "pistonball", {"batch_size": 8}),
    "dqn_thesis": ("dqn", "pistonball", {"batch_size": 8, "standardisation": "thesis"}),
    "jad3": ("jad3", "pistonball_continuous", {"batch_size": 8, "start_steps": 60, "policy_delay": 2,
                                               "critic_clip_per_approximation": True}),
    "facmac": ("facmac", "pistonball_continuous", {"batch_size": 8}),
    "iql_continuous": ("iql_continuous", "pistonball_continuous", {"batch_size": 8}),
    "maddpg": ("maddpg", "pistonball_continuous", {"batch_size": 8}),
    "td3": ("td3", "pistonball_continuous", {"batch_size": 8}),
}


def _experiment(name: str):
    from decomarl.training.trainer import Trainer
    alg, env, overrides = CASES[name]
    return Trainer(make_cfg(alg, env, {**SMALL, **overrides}), RecordingLogger(), None)


def _weights(exp) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in exp.mac.state_dict().items()}


@pytest.mark.parametrize("name", list(CASES))
def test_every_tensor_of_a_run_follows_its_device(name):
    plain = _experiment(name)
    plain_result = plain.train()
    strict = _experiment(name)
    with torch.device("meta"):  # a tensor made without naming its device lands here and fails
        strict_result = strict.train()
    assert plain.n_updates > 0
    assert strict_result["test_return_mean"] == plain_result["test_return_mean"]
    a, b = _weights(plain), _weights(strict)
    assert a.keys() == b.keys()
    for k in a:
        assert b[k].device.type == "cpu" and torch.equal(a[k], b[k]), k
    plain.close()
    strict.close()


@pytest.mark.parametrize("bad, says", [("cuda", "sees no CUDA GPU"), ("gpu", "must be cpu, cuda")])
def test_a_device_that_is_not_there_is_a_one_line_error(bad, says, tmp_path):
    if bad == "cuda" and torch.cuda.is_available():
        pytest.skip("this machine has a CUDA GPU")
    proc = subprocess.run([sys.executable, "src/main.py", "--config=qmix", "--env-config=pistonball", "with",
                           f"device={bad}", "t_max=100", f"local_results_path={tmp_path}"],
                          capture_output=True, text=True, cwd=str(ROOT))
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "device:" in lines[0] and says in lines[0], proc.stderr
    assert not any(tmp_path.iterdir())  # no run directory


def test_auto_is_the_gpu_when_there_is_one_else_the_cpu():
    from decomarl.utils.device import resolve_device
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    assert resolve_device("CPU") == torch.device("cpu")


def test_a_draw_is_the_same_whatever_the_device():
    from decomarl.utils.device import draw
    g1, g2 = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    target = torch.device("cuda") if torch.cuda.is_available() else torch.device("meta")
    moved = draw(torch.randn, (4, 3), generator=g1, device=target)
    here = draw(torch.randn, (4, 3), generator=g2, device=torch.device("cpu"))
    assert moved.device.type == target.type and moved.shape == here.shape
    if target.type == "cuda":
        assert torch.equal(moved.cpu(), here)
    assert torch.equal(g1.get_state(), g2.get_state())  # the generator advanced alike


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
@pytest.mark.parametrize("name", list(CASES))
def test_an_update_on_the_gpu_matches_the_cpu(name):
    """The same seed on both devices: the same initial weights and one update from the same batch
    agree to float tolerance (GPU kernels round differently)."""
    alg, env, overrides = CASES[name]
    from decomarl.training.trainer import Trainer
    exps = {d: Trainer(make_cfg(alg, env, {**SMALL, **overrides, "device": d}), RecordingLogger(), None)
            for d in ("cpu", "cuda")}
    for d, exp in exps.items():
        data, _ = exp.runner.run(test_mode=False)
        exp.buffer.insert(data)
    cpu_w = _weights(exps["cpu"])
    for k, v in _weights(exps["cuda"]).items():
        assert torch.equal(v.cpu(), cpu_w[k]), k  # built on the CPU, then moved
    batch_size = min(int(exps["cpu"].cfg.batch_size), exps["cpu"].buffer.size)
    stats = {d: exp.learner.train(exp.buffer.sample(batch_size), exp.runner.t_env) for d, exp in exps.items()}
    for k, v in stats["cpu"].items():
        assert stats["cuda"][k] == pytest.approx(v, rel=1e-3, abs=1e-4), k
    cpu_w = _weights(exps["cpu"])
    for k, v in _weights(exps["cuda"]).items():
        torch.testing.assert_close(v.cpu(), cpu_w[k], rtol=1e-3, atol=1e-5)
    for exp in exps.values():
        exp.close()
