"""Short learning runs that can fail, each against a random-policy baseline measured in the test.

The baseline is a uniform-random policy in the action Box, run on the same test seeds
(``test_seed`` .. ``test_seed + test_nepisode - 1``) as the learned policy's final test; it is
measured ``RANDOM_REPEATS`` times with different random streams and the *best* repeat is used.

Measured on 2-core machines (loaded, CPU, torch 1 thread); every run is deterministic for its seed
on one CPU model, but these tiny budgets are not robust across seeds or CPU models (numbers below),
so the tests pin the seeds rather than claim more:

* Continuous Pistonball, 5 pistons, 10 test episodes (seeds 1000000..1000009):
  random policy 30.7 / 29.8 / 54.1 (three random streams; 5-episode means ranged -27..56);
  the untrained actor of seed 2: 39.3.
  Each method gets two seeds and must learn on one: the same seed on another CPU model (other
  float rounding) can end elsewhere. Intel Xeon numbers first, AMD EPYC ones after.
  - JAD3, t_max 1500, seed 5: final test 91.8 (15.2 at 600 steps, 31.0 at 1100); ~11 s. AMD EPYC:
    seed 4 96.2 (seeds 1..4: 49.3, 81.4, −28.1, 96.2), seed 5 90.6 but 32.7 steps per test episode.
    Seeds 1..8 at t_max 1500: final 49.3, 84.9, −44.4, 43.3, 91.8, 49.3, 49.3, −9.1 (49.3 is
    the saturated-actor value). Flag 4 against the piston's top edge instead of its body
    (``env_args.flag4_reference=top``, the earlier default) gave seed 2 96.8 at 1500 and seeds
    1..5 at 2500 54.5, 97.0, 42.5, 32.8, 97.2: at this budget any change moves a seed's outcome.
  - FACMAC, t_max 1500, seed 2: final test 88.0 (91.6 at 500, 94.9 at 1100); ~7 s. AMD EPYC: seed 2
    72.8, seed 5 94.2 (seeds 1..5: 32.8, 72.8, 32.7, 22.3, 94.2). With flag 4
    against the top edge: 95.4, and seeds 1..5 with t_max 2500: final 32.8,
    97.7, 11.6, 78.8, 61.8 (worse than JAD3, as in the thesis).
* ManyAgent Swimmer 2x2 through the single-agent view, 200-step episodes, 3 test episodes:
  random policy -13.1 / 0.6 / -7.1 / -7.4 / -7.1 (five streams); zero action -0.6.
  - TD3 (64 units instead of 256 to fit the time budget), t_max 6000, one update per step,
    seed 2: final test 32.9 (-11.4 untrained, 17.9 at 2k, 27.6 at 4k); ~17 s. Earlier code: 28.6;
    seeds 1, 3, 4: 15.6, 38.1, 30.7.
    With the default 256 units, seed 1 reached 19.4 at 4k steps (46 s).
"""
from __future__ import annotations

import time

import numpy as np
import pytest

from decomarl.studies.random_policy import random_policy_tests

from conftest import QUIET, make_cfg, train_in_process

pytestmark = pytest.mark.slow  # learning runs

RANDOM_REPEATS = 3


def random_baseline(cfg, repeats: int = RANDOM_REPEATS) -> list[dict[str, float]]:
    """Test-phase stats of a uniform random policy on the run's test seeds, per random stream."""
    return random_policy_tests(cfg, repeats)


def train(cfg) -> tuple[dict, list[tuple[int, float]], float]:
    t0 = time.time()
    result, logger = train_in_process(cfg)
    return result, logger.recent["test_return_mean"], time.time() - t0


PISTONBALL = {
    # alg: (seeds, t_max); see the module docstring for the numbers behind these choices. A run is
    # deterministic on one CPU model but its float rounding differs between models, and at this
    # budget that moves a seed's outcome, so each method gets two seeds and must learn on one.
    "jad3": ((5, 4), 1500),
    "facmac": ((2, 5), 1500),
}
# The thesis's continuous-Pistonball defaults start learning after 1,000-2,500 uniform steps and
# test every 1,000; these tiny budgets need updates from the first episode, one per step, lr 1e-3,
# the one-layer mixer hypernetworks, no policy delay and the fixed test seeds.
QUICK = {"start_steps": 0, "learning_starts": 0, "update_schedule": "round", "sigma_schedule": "zero",
         "extra_update_on_termination": False,
         "actor_lr": 1e-3, "critic_lr": 1e-3, "optimizer_epsilon": 1e-8, "actor_optimizer_epsilon": None,
         "critic_optimizer_epsilon": None, "mixer_args.hypernet_layers": 1, "mixer_args.hypernet_embed": 64,
         "test_seeding": "each", "test_seed": 1_000_000, "buffer_size": 100_000}
QUICK_JAD3 = {"policy_delay": 1, "policy_delay_first": False}


def learned_pistonball_5(alg: str, seed: int, t_max: int) -> tuple[bool, str]:
    """Train ``alg`` on 5 pistons; whether its final test is near the optimum, and a report."""
    cfg = make_cfg(alg, "pistonball_continuous", {
        **QUICK, **(QUICK_JAD3 if alg == "jad3" else {}), **QUIET, "save_model": False, "seed": seed, "env_args.n_pistons": 5, "t_max": t_max,
        "test_interval": 500, "log_interval": 10**6, "test_nepisode": 10, "batch_size_run": 1})
    rand = random_baseline(cfg)
    rand_best = max(r["test_return_mean"] for r in rand)
    rand_len = min(r["test_ep_length_mean"] for r in rand)
    result, curve, wall = train(cfg)
    final = result["test_return_mean"]
    msg = (f"{alg} seed {seed}: final test return {final:.1f}, length {result['test_ep_length_mean']:.1f} "
           f"(curve {[(t, round(v, 1)) for t, v in curve]}, {wall:.0f} s); random {[round(r['test_return_mean'], 1) for r in rand]}")
    assert result["t_env"] >= t_max
    # near the optimum (~97 on 5 pistons) and far above the best random stream (~54), and the ball
    # reaches the wall fast in (nearly) every test episode: random policies take 64-121 cycles
    return final >= max(85.0, rand_best + 25.0) and result["test_ep_length_mean"] <= min(30.0, rand_len / 2), msg


@pytest.mark.parametrize("alg", list(PISTONBALL))
def test_learns_continuous_pistonball_5(alg):
    seeds, t_max = PISTONBALL[alg]
    reports = []
    for seed in seeds:
        ok, msg = learned_pistonball_5(alg, seed, t_max)
        print(msg)
        reports.append(msg)
        if ok:
            return
    raise AssertionError("; ".join(reports))


def test_td3_learns_single_agent_swimmer_2x2():
    cfg = make_cfg("td3", "swimmer", {
        **QUIET, "save_model": False, "seed": 2, "env_args.max_episode_steps": 200, "t_max": 6000,
        "test_interval": 2000, "log_interval": 10**6, "test_nepisode": 3, "batch_size_run": 1, "gamma": 0.99,
        "updates_per_round": 0, "buffer_size": 50000, "actor_hidden_dim": 64, "critic_hidden_dim": 64,
        # the saved configuration's 25,000 start steps and σ 0.5 do not fit a 6,000-step budget
        "start_steps": 0, "learning_starts": 0, "batch_size": 100, "sigma_start": 0.2, "sigma_schedule": "zero",
        "target_sigma_start": 0.2, "target_sigma_finish": 0.2, "policy_delay_first": False,
        "test_seed": 1_000_000, "test_seeding": "each"})
    assert cfg.single_agent_view
    rand = random_baseline(cfg, repeats=5)
    rand_best = max(r["test_return_mean"] for r in rand)
    result, curve, wall = train(cfg)
    final = result["test_return_mean"]
    msg = (f"td3: final test return {final:.1f} (curve {[(t, round(v, 1)) for t, v in curve]}, {wall:.0f} s); "
           f"random {[round(r['test_return_mean'], 1) for r in rand]}")
    print(msg)
    assert np.isfinite(final)
    # clearly forward: random streams score -13..+1 over 200 steps
    assert final >= max(15.0, rand_best + 15.0), msg
    assert final > curve[0][1] + 15.0, msg  # and well above the untrained actor
