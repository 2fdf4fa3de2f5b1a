"""DecoMARL's TD3 update beside a plain PyTorch TD3 update of the same shapes.

The plain update is CleanRL's ``td3_continuous_action.py`` update written out (``PlainTD3``): an
actor and two Q networks of ``nn.Linear`` layers (256-256 here, as the recipe), ``torch.optim.Adam``
with PyTorch's defaults (one optimiser for both Q networks), the actor and the targets every
``policy_delay``-th update, the targets' Polyak update parameter by parameter, and, to do the
maths ours does, gradient-norm clips at the recipe's values (``--no-clip``: none, as CleanRL).
Ours is ``learner.train`` of ``--config=td3 --env-config=swimmer`` (Swimmer 2x2 as one agent,
batch 256) with the recipe's ``compile`` setting or ``--compile``.

Both update on the same batches, sampled from one buffer of exploration data, in alternating
blocks of ``--block`` updates for ``--rounds`` rounds (one torch thread). Printed: the median
process-CPU and wall ms per update of each, their ratio, and per update (over one policy-delay
cycle, eager) the GFLOP and aten ops each dispatches, which do not depend on the machine's load.

    python bench/td3_plain.py [--rounds 5] [--block 100] [--compile true|false] [--no-clip] [--threads 1]
"""
from __future__ import annotations

import argparse
import copy
import statistics
import time
from typing import Any

import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.utils.flop_counter import FlopCounterMode

from floor import OpCounter, build, fill


class Actor(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, hidden: int, low: torch.Tensor, high: torch.Tensor) -> None:
        super().__init__()
        self.fc1, self.fc2, self.fc_mu = nn.Linear(obs_dim, hidden), nn.Linear(hidden, hidden), nn.Linear(hidden, act_dim)
        self.register_buffer("action_scale", (high - low) / 2)
        self.register_buffer("action_bias", (high + low) / 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.fc2(F.relu(self.fc1(x))))
        return torch.tanh(self.fc_mu(x)) * self.action_scale + self.action_bias


class QNetwork(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1, self.fc2, self.fc3 = nn.Linear(obs_dim + act_dim, hidden), nn.Linear(hidden, hidden), nn.Linear(hidden, 1)

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return self.fc3(F.relu(self.fc2(F.relu(self.fc1(torch.cat([x, a], 1))))))


class PlainTD3:
    """CleanRL's TD3 update on the single agent of a ``TransitionBatch``."""

    def __init__(self, cfg: Any, obs_dim: int, act_dim: int, low: torch.Tensor, high: torch.Tensor, clip: bool) -> None:
        self.cfg, self.low, self.high, self.clip = cfg, low, high, clip
        self.actor = Actor(obs_dim, act_dim, int(cfg.actor_hidden_dim), low, high)
        self.qf1, self.qf2 = (QNetwork(obs_dim, act_dim, int(cfg.critic_hidden_dim)) for _ in range(2))
        self.target_actor, self.qf1_target, self.qf2_target = (copy.deepcopy(m) for m in (self.actor, self.qf1, self.qf2))
        self.q_optimizer = torch.optim.Adam(list(self.qf1.parameters()) + list(self.qf2.parameters()), lr=cfg.critic_lr)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.n_updates = 0

    def train(self, batch: Any, sigma: float) -> None:
        cfg = self.cfg
        obs, actions, next_obs = batch.obs[:, 0], batch.actions[:, 0], batch.next_obs[:, 0]
        with torch.no_grad():
            noise = (torch.randn_like(actions) * sigma).clamp(-cfg.target_noise_clip, cfg.target_noise_clip)
            next_actions = (self.target_actor(next_obs) + noise).clamp(self.low, self.high)
            next_q = torch.min(self.qf1_target(next_obs, next_actions), self.qf2_target(next_obs, next_actions))
            y = batch.reward.flatten() + (1 - batch.terminated.flatten()) * cfg.gamma * next_q.view(-1)
        qf_loss = F.mse_loss(self.qf1(obs, actions).view(-1), y) + F.mse_loss(self.qf2(obs, actions).view(-1), y)
        self.q_optimizer.zero_grad()
        qf_loss.backward()
        if self.clip:
            nn.utils.clip_grad_norm_(list(self.qf1.parameters()) + list(self.qf2.parameters()), cfg.critic_grad_norm_clip)
        self.q_optimizer.step()
        self.n_updates += 1
        if (self.n_updates - 1) % int(cfg.policy_delay) == 0:  # the recipe's: at updates 1, 3, 5, ...
            actor_loss = -self.qf1(obs, self.actor(obs)).mean()
            self.actor_optimizer.zero_grad()
            actor_loss.backward()
            if self.clip:
                nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.actor_grad_norm_clip)
            self.actor_optimizer.step()
            tau = cfg.target_tau
            for net, target in ((self.actor, self.target_actor), (self.qf1, self.qf1_target), (self.qf2, self.qf2_target)):
                for param, target_param in zip(net.parameters(), target.parameters()):
                    target_param.data.copy_(tau * param.data + (1 - tau) * target_param.data)


def block(update: Any, batches: list[Any]) -> tuple[float, float]:
    """Median process-CPU and wall ms of one update over ``batches``."""
    cpus, walls = [], []
    for b in batches:
        c, w = time.process_time(), time.perf_counter()
        update(b)
        cpus.append(time.process_time() - c)
        walls.append(time.perf_counter() - w)
    return 1e3 * statistics.median(cpus), 1e3 * statistics.median(walls)


def counts(update: Any, batches: list[Any]) -> tuple[float, float]:
    """GFLOP and aten ops of one update, averaged over ``batches``, after one uncounted pass."""
    for b in batches:
        update(b)
    with FlopCounterMode(display=False) as flops, OpCounter() as ops:
        for b in batches:
            update(b)
    return flops.get_total_flops() / len(batches) / 1e9, ops.n / len(batches)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--block", type=int, default=100, help="updates per timed block")
    ap.add_argument("--compile", choices=("true", "false"), default=None, help="ours: compiled losses (default: the recipe's)")
    ap.add_argument("--no-clip", action="store_true", help="plain: no gradient-norm clip (CleanRL's)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    over = {} if args.compile is None else {"compile": args.compile == "true"}
    ours_exp, eager_exp = build("td3", "swimmer", over, args.threads), build("td3", "swimmer", {"compile": False}, args.threads)
    try:
        fill(ours_exp)
        ours, cfg, info = ours_exp.learner, ours_exp.cfg, ours_exp.learner.info
        low, high = torch.tensor(info.action_low, dtype=torch.float32), torch.tensor(info.action_high, dtype=torch.float32)
        size = int(cfg.batch_size)
        sample = lambda: ours_exp.buffer.sample(size)  # noqa: E731
        obs_dim, act_dim = sample().obs.shape[-1], sample().actions.shape[-1]
        plain = PlainTD3(cfg, obs_dim, act_dim, low, high, clip=not args.no_clip)
        t_env = ours_exp.runner.t_env
        sigma = ours.target_sigma_now(t_env)
        run_ours = lambda b: ours.train(b, t_env)  # noqa: E731
        run_plain = lambda b: plain.train(b, sigma)  # noqa: E731
        cycle = [sample() for _ in range(int(cfg.policy_delay))]
        eager = eager_exp.learner
        print(f"TD3 update, Swimmer 2x2 as one agent: obs {obs_dim}, actions {act_dim}, hidden "
              f"{cfg.actor_hidden_dim}/{cfg.critic_hidden_dim}, batch {size}, policy_delay {cfg.policy_delay}, "
              f"ours compile={bool(cfg.compile)}, plain clip={not args.no_clip}, {args.threads} thread(s)")
        for name, update in (("ours (eager twin)", lambda b: eager.train(b, t_env)), ("plain", run_plain)):
            gflop, ops = counts(update, cycle)
            print(f"  {name}: {gflop:.4f} GFLOP, {ops:.0f} aten ops per update")
        for fn in (run_ours, run_plain):  # warm-up (ours compiles here)
            for _ in range(10):
                fn(sample())
        res: dict[str, list[tuple[float, float]]] = {"ours": [], "plain": []}
        for r in range(args.rounds):
            batches = [sample() for _ in range(args.block)]
            for name, fn in (("ours", run_ours), ("plain", run_plain)) if r % 2 == 0 else (("plain", run_plain), ("ours", run_ours)):
                res[name].append(block(fn, batches))
        med = {k: (statistics.median(c for c, _ in v), statistics.median(w for _, w in v)) for k, v in res.items()}
        for k, (c, w) in med.items():
            print(f"  {k}: {c:.2f} ms CPU, {w:.2f} ms wall per update (median of {args.rounds} blocks of {args.block})")
        print(f"  plain / ours: {med['plain'][0] / med['ours'][0]:.2f}x (CPU), {med['plain'][1] / med['ours'][1]:.2f}x (wall)")
    finally:
        ours_exp.close()
        eager_exp.close()


if __name__ == "__main__":
    main()
