"""Per-step cost of collecting experience: EpisodeRunner.run, DiscreteController.select_actions, the adapter.

Prints µs per env step for each piece (median of --reps blocks), then a cProfile of training episodes.

    python bench/profile_rollout.py --reps 5 --steps 2000 [--cprofile]
"""
from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import statistics
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import make_experiment  # noqa: E402


def per_call_us(fn, n, reps):
    fn()
    out = []
    for _ in range(reps):
        t = time.process_time()
        for _ in range(n):
            fn()
        out.append((time.process_time() - t) / n)
    return 1e6 * statistics.median(out)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--steps", type=int, default=2000, help="calls per timing block")
    p.add_argument("--episodes", type=int, default=8, help="episodes per runner.run timing")
    p.add_argument("--cprofile", action="store_true")
    args = p.parse_args()
    exp = make_experiment(1, n_episodes=0)
    runner, mac, env = exp.runner, exp.mac, exp.runner.env
    n, A = runner.info.n_agents, runner.info.n_actions
    print(f"{n} pistons; per-call process-CPU µs (median of {args.reps}); load avg {os.getloadavg()[0]:.2f}")
    rows = []

    def row(name, us):
        rows.append((name, us))
        print(f"  {name:62s} {us:8.1f} µs", flush=True)

    # whole episodes
    def episodes(test):
        steps = 0
        t = time.process_time()
        for _ in range(args.episodes):
            rec, _ = runner.run(test_mode=test, env=runner.test_env if test else None, seed=1 if test else None)
            steps += rec.length
        return 1e6 * (time.process_time() - t) / steps
    runner.t_env = 0
    row("runner.run, training episode (ε=1 at start), per step", statistics.median(episodes(False) for _ in range(3)))
    row("runner.run, greedy test episode, per step", statistics.median(episodes(True) for _ in range(3)))

    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, A, n)
    steps_done = [0]

    def env_step():
        env.step(acts)
        steps_done[0] += 1
        if steps_done[0] % 100 == 0:
            env.reset()
    row("adapter env.step (15 AEC steps + _observe)", per_call_us(env_step, args.steps, args.reps))
    row("adapter _observe", per_call_us(env._observe, args.steps, args.reps))
    row("adapter get_obs + get_state (copies)", per_call_us(lambda: (env.get_obs(), env.get_state()), args.steps, args.reps))
    row("env.get_avail_actions (copy of a cached array)", per_call_us(env.get_avail_actions, args.steps, args.reps))
    row("env.get_env_info", per_call_us(env.get_env_info, args.steps, args.reps))
    u = env._raw
    row("  _observe part: np.fromiter piston y positions",
        per_call_us(lambda: np.fromiter((q.position[1] for q in u.pistonList), np.float64, n), args.steps, args.reps))
    row("  _observe part: u.ball.position", per_call_us(lambda: u.ball.position, args.steps, args.reps))

    rec = runner.recorder
    rec.start(*env.reset(seed=0), env.get_avail_actions())
    mac.init_hidden(1)
    obs_t = torch.from_numpy(rec.obs[0]).unsqueeze(0)
    av_t = torch.from_numpy(rec.avail[0]).unsqueeze(0)
    row("torch.from_numpy(obs/avail).unsqueeze x2",
        per_call_us(lambda: (torch.from_numpy(rec.obs[0]).unsqueeze(0), torch.from_numpy(rec.avail[0]).unsqueeze(0)),
                    args.steps, args.reps))
    row("mac.select_actions, training (ε>0: multinomial + rand)",
        per_call_us(lambda: mac.select_actions(obs_t, av_t, 0, False), args.steps, args.reps))
    row("mac.select_actions, test (greedy)", per_call_us(lambda: mac.select_actions(obs_t, av_t, 0, True), args.steps, args.reps))
    from decomarl.components.action_selectors import epsilon_greedy
    with torch.no_grad():
        inp = mac.build_inputs(obs_t, mac.last_actions)
        row("  build_inputs", per_call_us(lambda: mac.build_inputs(obs_t, mac.last_actions), args.steps, args.reps))
        h = mac.hidden
        row("  agent forward (fc1, gru_cell, fc2)", per_call_us(lambda: mac.agent(inp, h), args.steps, args.reps))
        q, _ = mac.agent(inp, h)
        g = mac.generator
        row("  epsilon_greedy ε=0.5", per_call_us(lambda: epsilon_greedy(q, av_t, 0.5, g), args.steps, args.reps))
        row("  epsilon_greedy ε=0 (greedy)", per_call_us(lambda: epsilon_greedy(q, av_t, 0.0, g), args.steps, args.reps))
        row("    torch.multinomial(avail (15,2), 1)", per_call_us(
            lambda: torch.multinomial(av_t.reshape(-1, A), 1, generator=g), args.steps, args.reps))
        row("    alternative: (rand(avail.shape) * avail).argmax(-1)", per_call_us(
            lambda: (torch.rand(av_t.shape, generator=g) * av_t).argmax(-1), args.steps, args.reps))
        row("  mac.epsilon(t_env) schedule", per_call_us(lambda: mac.epsilon(1000), args.steps, args.reps))
    row("recorder.add", per_call_us(lambda: (setattr(rec, "length", 0), rec.add(acts, 0.0, False, False, rec.obs[0], rec.state[0], rec.avail[0])),
                                    args.steps, args.reps))

    if args.cprofile:
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(args.episodes):
            runner.run(test_mode=False)
        pr.disable()
        pstats.Stats(pr).sort_stats("tottime").print_stats(18)
    exp.close()


if __name__ == "__main__":
    main()
