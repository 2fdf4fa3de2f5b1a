"""The uniform random policy baseline: actions uniform over what is allowed, and its command line."""
from __future__ import annotations

import re
import subprocess
import sys

import torch

from decomarl.envs.base import EnvInfo
from decomarl.studies.random_policy import UniformRandomController

from conftest import ROOT


def _info(action_type: str, n_actions: int, low=(), high=()) -> EnvInfo:
    return EnvInfo(n_agents=2, obs_shape=3, state_shape=4, n_actions=n_actions, episode_limit=10,
                   action_type=action_type, action_low=low, action_high=high)


def test_discrete_picks_only_available_actions_uniformly():
    ctrl = UniformRandomController(_info("discrete", 3), seed=0)
    avail = torch.tensor([[[0, 1, 0], [1, 0, 1]]], dtype=torch.float32).expand(4000, 2, 3)
    actions = ctrl.select_actions(torch.zeros(4000, 2, 3), avail, 0, test_mode=True)
    assert actions.shape == (4000, 2)
    assert (actions[:, 0] == 1).all()  # agent 0 has one choice
    share = (actions[:, 1] == 0).float().mean().item()
    assert set(actions[:, 1].unique().tolist()) == {0, 2} and abs(share - 0.5) < 0.04


def test_continuous_actions_fill_the_box():
    ctrl = UniformRandomController(_info("continuous", 2, low=(-1.0, 0.0), high=(1.0, 10.0)), seed=0)
    a = ctrl.select_actions(torch.zeros(5000, 2, 3), None, 0, test_mode=True)
    assert a.shape == (5000, 2, 2)
    assert (a[..., 0] >= -1).all() and (a[..., 0] <= 1).all() and (a[..., 1] >= 0).all() and (a[..., 1] <= 10).all()
    torch.testing.assert_close(a.mean(dim=(0, 1)), torch.tensor([0.0, 5.0]), atol=0.15, rtol=0)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "decomarl.studies.random_policy", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


def test_command_line_prints_each_stream_and_their_mean():
    args = ["--repeats", "2", "--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=5",
            "test_nepisode=3"]
    out = _cli(*args)
    assert out.returncode == 0, out.stderr
    streams = [float(x) for x in re.findall(r"random stream \d: test_return_mean (-?[\d.]+)", out.stdout)]
    mean = float(re.search(r"mean over 2 streams: (-?[\d.]+)", out.stdout).group(1))
    assert len(streams) == 2 and abs(mean - sum(streams) / 2) < 0.011
    assert _cli(*args).stdout == out.stdout  # the same streams every time


def test_command_line_bad_key_is_one_line():
    out = _cli("--config=qmix", "--env-config=pistonball", "with", "no_such_key=1")
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "no_such_key" in out.stderr
