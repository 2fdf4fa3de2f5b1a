"""Measures the suggested src changes by monkeypatching them in (src/ itself is untouched).

  P1 GroupedLinear (one group): fused addmm on a 2-D view instead of ``x @ W[0] + b[0]``
  P2 epsilon_greedy: uniform random available action via ``(rand * avail).argmax`` instead of multinomial
Prints learner.train ms and runner.run µs/step, baseline vs patched, interleaved (A B A B ...) to
average out the load of other jobs; process-CPU time, torch 1 thread.

    python bench/suggested_patches.py --rounds 3
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import full_length_batch, make_experiment  # noqa: E402


def grouped_linear_forward(self, x):  # P1
    if self.n_groups == 1:
        w = self.weight[0]
        x2 = x.reshape(-1, x.shape[-1])
        y = torch.addmm(self.bias[0], x2, w) if self.bias is not None else x2 @ w
        return y.view(*x.shape[:-1], self.out_features)
    return _orig_gl(self, x)


def epsilon_greedy(q, avail, epsilon, generator=None):  # P2
    masked = q.masked_fill(avail == 0, float("-inf"))
    greedy = masked.argmax(dim=-1)
    if epsilon <= 0:
        return greedy
    random = (torch.rand(avail.shape, generator=generator) * avail).argmax(dim=-1)  # uniform over avail==1
    pick_random = torch.rand(greedy.shape, generator=generator) < epsilon
    return torch.where(pick_random, random, greedy)


def main() -> None:
    global _orig_gl
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--updates", type=int, default=5)
    p.add_argument("--episodes", type=int, default=6)
    args = p.parse_args()
    from decomarl.controllers import discrete as disc_mod
    from decomarl.modules.grouped import GroupedLinear
    _orig_gl = GroupedLinear.forward
    orig_eg = disc_mod.epsilon_greedy
    exp = make_experiment(1)
    batch = full_length_batch(exp)
    runner = exp.runner
    runner.t_env = 5000  # ε ≈ 0.84 (training-mode path)

    def set_patch(on):
        GroupedLinear.forward = grouped_linear_forward if on else _orig_gl
        disc_mod.epsilon_greedy = epsilon_greedy if on else orig_eg

    def upd_ms():
        exp.learner.train(batch, 0)
        t = time.process_time()
        for _ in range(args.updates):
            exp.learner.train(batch, 0)
        return 1e3 * (time.process_time() - t) / args.updates

    def step_us(test):
        steps, t = 0, time.process_time()
        for _ in range(args.episodes):
            rec, _ = runner.run(test_mode=test, env=runner.test_env if test else None, seed=1 if test else None)
            steps += rec.length
        runner.t_env = 5000
        return 1e6 * (time.process_time() - t) / steps

    res = {k: [] for k in ("upd0", "upd1", "tr0", "tr1", "te0", "te1")}
    for _ in range(args.rounds):
        for on in (0, 1):
            set_patch(on)
            res[f"upd{on}"].append(upd_ms())
            res[f"tr{on}"].append(step_us(False))
            res[f"te{on}"].append(step_us(True))
    set_patch(False)
    m = {k: statistics.median(v) for k, v in res.items()}
    print(f"load avg {os.getloadavg()[0]:.2f}; medians over {args.rounds} interleaved rounds (process CPU)")
    print(f"  learner.train ms/update        baseline {m['upd0']:7.1f}   patched {m['upd1']:7.1f}   x{m['upd0'] / m['upd1']:.2f}")
    print(f"  runner.run training µs/step    baseline {m['tr0']:7.1f}   patched {m['tr1']:7.1f}   x{m['tr0'] / m['tr1']:.2f}")
    print(f"  runner.run test µs/step        baseline {m['te0']:7.1f}   patched {m['te1']:7.1f}   x{m['te0'] / m['te1']:.2f}")
    exp.close()


if __name__ == "__main__":
    main()
