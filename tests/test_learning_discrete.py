"""Learning tests: QMIX, VDN and IQL on 5-piston Pistonball must clearly beat a random policy.

Each method trains in-process for 4000 env steps (ε 1 -> 0.05 over 2000), seed 1, then its
greedy policy is tested on the default 25 test seeds 1000000..1000024.

Measured on this machine (2 cores, loaded), 5 pistons, max_cycles 125, time penalty -0.25:

* uniform random policy on those 25 seeds: mean 38 (± 65 per episode; 25..49 between RNG
  streams of 4 rollouts per seed); ``random_return()`` below gives 43.9 (4 rollouts, rng 0);
* "all pistons down" (a degenerate policy undertrained nets often fall into): 56.3;
* the learned greedy policies with these settings (seeds 1/2/3):
  QMIX 96.9 / 96.4 / 96.2, VDN 96.7 / 90.4 / 95.9, IQL 96.7 / 96.6 / 92.9 (≈ 97 is about optimal:
  the ball reaches the wall in a handful of steps).

The pass mark is halfway between the random baseline (recomputed here) and 97, i.e. ≈ 70: a
degenerate policy (56) or a random one (≈ 40) fails it.
"""
from __future__ import annotations

import numpy as np
import pytest

from decomarl.envs.pistonball import PistonballEnv

from conftest import make_cfg, random_pistonball_return, train_in_process

pytestmark = pytest.mark.slow  # learning runs

N_PISTONS = 5
TEST_SEEDS = range(1_000_000, 1_000_025)
RANDOM_RETURN_MEASURED = 38.0   # random policy, 5 pistons, mean over 3 RNG streams x 4 rollouts x 25 seeds
NEAR_OPTIMAL_RETURN = 97.0      # best learned greedy return measured on these seeds

COMMON = {
    "env_args.n_pistons": N_PISTONS, "t_max": 4000, "epsilon_anneal_time": 2000, "batch_size": 8,
    "target_update_mode": "soft", "target_tau": 0.05, "test_interval": 4000, "log_interval": 4000,
    "save_model": False, "use_tensorboard": False, "use_tqdm": False, "seed": 1,
}
PER_METHOD = {
    "qmix": {},
    "vdn": {"grad_norm_clip": 10.0},  # vdn.yaml's 0.5 learns too slowly for a 4k-step test
    "iql": {},                        # iql.yaml: 256 hidden units
}


def random_return(n_pistons: int = N_PISTONS, rollouts: int = 4, seed: int = 0) -> float:
    """Mean return of uniformly random actions over the test seeds (deterministic given ``seed``)."""
    return random_pistonball_return(n_pistons, rollouts, seed)



@pytest.fixture(scope="module")
def random_baseline() -> float:
    value = random_return()
    # the env has not drifted far from what was measured when the thresholds were chosen
    assert abs(value - RANDOM_RETURN_MEASURED) < 20, value
    return value


def test_all_down_policy_is_below_the_pass_mark(random_baseline):
    """The pass mark must reject the degenerate 'all down' policy, or the learning tests prove little."""
    env = PistonballEnv(n_pistons=N_PISTONS, time_penalty=-0.25)
    returns = []
    for s in TEST_SEEDS:
        env.reset(seed=s)
        total, done = 0.0, False
        while not done:
            r, term, trunc, _ = env.step(np.zeros(N_PISTONS, int))
            total += r
            done = term or trunc
        returns.append(total)
    env.close()
    threshold = (random_baseline + NEAR_OPTIMAL_RETURN) / 2
    assert np.mean(returns) < threshold


@pytest.mark.parametrize("alg", ["qmix", "vdn", "iql"])
def test_method_beats_random_policy(alg, random_baseline):
    cfg = make_cfg(alg, overrides={**COMMON, **PER_METHOD[alg]})
    assert cfg.test_seed == TEST_SEEDS[0] and cfg.test_nepisode == len(TEST_SEEDS)
    result, logger = train_in_process(cfg)
    learned = result["test_return_mean"]
    threshold = (random_baseline + NEAR_OPTIMAL_RETURN) / 2
    assert result["t_env"] >= COMMON["t_max"]
    assert "loss" in logger.recent  # it really trained
    assert learned > threshold, (f"{alg}: greedy test return {learned:.1f} <= {threshold:.1f} "
                                 f"(random {random_baseline:.1f}, near-optimal {NEAR_OPTIMAL_RETURN})")
