"""Test returns of a uniform random policy, the baseline a learning curve is read against::

    python -m decomarl random_policy --config=jad3 --env-config=gym_split [--repeats 3] [with key=value ...]

The config is built and checked as ``src/main.py`` does; the run's own runner plays its test
phase (``test_nepisode`` episodes on the test seeds, as every test of a run with that config)
with actions drawn uniformly: among each agent's available choices (discrete) or in the action
Box (continuous). Each repeat uses its own random stream; one line per repeat, then their mean.
The run seed is ``with seed=S`` (0 when not given, printed): where ``test_seed`` is null the test
episodes are seeded from it, as in the run.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np
import torch

from ..errors import ConfigError
from ..config.view import FrozenConfig
from ..envs.base import EnvInfo
from ..registry import RegistryError, runners


class UniformRandomController:
    """A controller with no network: uniform actions in training and test mode alike."""

    def __init__(self, info: EnvInfo, seed: int) -> None:
        self.discrete = info.action_type == "discrete"
        self.n_actions = info.n_actions
        if not self.discrete:
            self.low = torch.tensor(info.action_low, dtype=torch.float32)
            self.high = torch.tensor(info.action_high, dtype=torch.float32)
        self.generator = torch.Generator().manual_seed(int(seed))

    def init_hidden(self, batch_size: int) -> None:  # no recurrent state
        pass

    def select_actions(self, obs: torch.Tensor, avail: torch.Tensor | None, t_env: int, test_mode: bool) -> torch.Tensor:
        """``obs (B, N, ·)`` -> ``(B, N)`` choices (uniform over ``avail``'s ones) or ``(B, N, A)`` in the Box."""
        lead = obs.shape[:-1]
        if self.discrete:
            weights = torch.ones(*lead, self.n_actions) if avail is None else avail.float()
            picks = torch.multinomial(weights.reshape(-1, self.n_actions), 1, generator=self.generator)
            return picks.view(lead)
        u = torch.rand((*lead, self.n_actions), generator=self.generator)
        return self.low + u * (self.high - self.low)

    def exploration(self, t_env: int) -> dict[str, float]:
        return {}


def random_policy_tests(cfg: Any, repeats: int = 3) -> list[dict[str, float]]:
    """The test-phase stats (``test_return_mean`` ...) of ``repeats`` random streams (seeds 0, 1, ...)."""
    runner = runners.get(cfg.runner)(cfg)
    try:
        out = []
        for k in range(repeats):
            runner.setup(UniformRandomController(runner.info, seed=k))
            out.append(runner.run_tests())
        return out
    finally:
        runner.close()


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m decomarl random_policy",
                                 description=__doc__.strip().splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="random streams (default 3)")
    args, rest = ap.parse_known_args(argv)
    if args.repeats < 1:
        ap.error("--repeats: must be at least 1")
    from ..main import prepare  # the run's own parsing and config check
    try:
        _, _, _, _, cfg = prepare(rest)
    except (ConfigError, RegistryError, ValueError, FileNotFoundError) as e:
        print(f"decomarl random_policy: error: {e}", file=sys.stderr)
        return 2
    cfg.setdefault("seed", 0)
    stats = random_policy_tests(FrozenConfig(cfg), args.repeats)
    n = int(cfg["test_nepisode"])
    print(f"uniform random actions, run seed {cfg['seed']}, test seeds as the run's tests")
    for k, s in enumerate(stats):
        print(f"random stream {k}: test_return_mean {s['test_return_mean']:.2f} ± {s['test_return_std']:.2f} "
              f"over {n} episodes, length {s['test_ep_length_mean']:.1f}")
    means = [s["test_return_mean"] for s in stats]
    print(f"mean over {len(means)} streams: {np.mean(means):.2f} (min {min(means):.2f}, max {max(means):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
