"""Would computing K seeds' updates as one stacked computation be faster than K updates?

For each case, K learners (seeds 0..K-1) are built from the real config and their buffers filled
from real episodes; then one loss forward + backward per seed is timed three ways, alternating:

- ``separate``: the K learners one after another, each with its own weights (what K runs do);
- ``wide``: one learner over K·N agents whose networks hold K weight sets (every group of the
  case repeated K times, e.g. ``shared`` -> K blocks of N agents), so each layer runs once for
  all seeds as a grouped ``baddbmm`` — the layout a seed axis would use. An estimate: its mixer
  mixes K·N agents at once where K replicas would mix N each (about the same arithmetic);
- ``vmap``: the joint update of ``seeds=[...]`` with ``replica_update: joint``
  (``learners/replicated.py``: ``torch.func.vmap`` over the K weight sets and batches, one
  backward); the actor-critic learners only (not for recurrent agents: no batching rule for
  ``aten::gru``).

Printed: the cost of one seed's update in each mode and the speed-up over ``separate``.
Stacking removes per-op overhead only; where the update's arithmetic dominates (batch 100 with
15 agents and twin critics, 125-step GRU sequences) it gains little on a CPU.

    python bench/stacked_seeds.py [--k 1 2 5] [--reps 5] [--only jad3,qmix,jad3_small]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from typing import Any, Callable

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import make_experiment  # noqa: E402
from decomarl.learners.replicated import joint_backward, joint_call  # noqa: E402

# name -> (alg, env, overrides, episodes to fill the buffer, what the loss covers)
CASES: dict[str, tuple[str, str, dict, int, str]] = {
    "jad3": ("jad3", "pistonball_continuous", {"compile": False}, 4,
             "JAD3 critic loss, 15 pistons, batch 100, the thesis's sizes"),
    "qmix": ("qmix", "pistonball", {}, 25,
             "QMIX agent GRU over 20 whole episodes + mixer, 15 pistons"),
    "jad3_small": ("jad3", "pistonball_continuous",
                   {"compile": False, "env_args.n_pistons": 5, "batch_size": 32, "actor_hidden_dim": 32,
                    "critic_hidden_dim": 32}, 4,
                   "JAD3 critic loss, 5 pistons, batch 32, 32-unit nets (overhead-bound)"),
}


class _Loss(torch.nn.Module):
    """The learner's modules as children, so ``functional_call`` can swap all their weights;
    ``forward`` computes that learner's loss on a batch given as a tuple of tensors."""

    def __init__(self, learner: Any, batch_type: type, loss: Callable) -> None:
        super().__init__()
        names = ("mac", "target_mac", "critic", "target_critic", "mixer", "target_mixer")
        self.parts = torch.nn.ModuleDict({n: getattr(learner, n) for n in names
                                          if isinstance(getattr(learner, n, None), torch.nn.Module)})
        self.learner, self.batch_type, self.loss = learner, batch_type, loss

    def forward(self, *tensors: torch.Tensor) -> torch.Tensor:
        n = len(dataclasses.fields(self.batch_type))
        return self.loss(self.learner, self.batch_type(*tensors[:n]), *tensors[n:])


def q_loss(learner: Any, batch: Any) -> torch.Tensor:
    """Agent Q-values over whole episodes, the taken actions' Q mixed, squared (the bulk of a
    Q-learner update)."""
    q = learner.mac.q_sequence(batch)[:, :-1]
    chosen = q.gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1)
    return learner.mixer(chosen, batch.state[:, :-1]).pow(2).mean()


def critic_loss(learner: Any, batch: Any, *noise: torch.Tensor) -> torch.Tensor:
    return learner.critic_loss(batch, *noise)[0]


def fields(batch: Any) -> list[torch.Tensor]:
    return [getattr(batch, f.name) for f in dataclasses.fields(batch)]


GROUP_KEYS = {"qmix": ("agent_groups",), "jad3": ("actor_groups", "critic_groups")}


def _batch(exp: Any, alg: str) -> Any:
    """A batch from the run's buffer; episode batches padded to the episode limit (so they stack)."""
    b = exp.buffer.sample(int(exp.cfg.batch_size))
    if alg != "qmix":
        return b
    limit = exp.runner.info.episode_limit
    return dataclasses.replace(b, **{f.name: _pad_time(getattr(b, f.name), b.max_t, limit)
                                     for f in dataclasses.fields(b)})


def _noise(exp: Any, batch: Any) -> tuple[torch.Tensor, ...]:
    return (exp.learner.target_noise(batch, 0),) if hasattr(exp.learner, "target_noise") else ()


def _repeated(spec: Any, n: int, k: int) -> Any:
    """The groups ``spec`` of n agents for K·n agents: each replica's agents keep their own groups."""
    if spec == "individual":
        return spec
    groups = [list(range(n))] if spec == "shared" else spec
    return [[a + r * n for a in g] for r in range(k) for g in groups]


def setup(case: str, k: int) -> dict[str, Callable[[], None]]:
    """The timed callables of each mode, each doing the K seeds' loss forward + backward once."""
    alg, env, overrides, episodes, _ = CASES[case]
    loss = q_loss if alg == "qmix" else critic_loss
    exps = [make_experiment(n_episodes=episodes, overrides={**overrides, "seed": s}, alg=alg, env=env)
            for s in range(k)]
    batches = [_batch(e, alg) for e in exps]
    noise = [_noise(e, b) for e, b in zip(exps, batches)]
    mods = [_Loss(e.learner, type(b), loss) for e, b in zip(exps, batches)]

    def separate() -> None:
        for m, b, x in zip(mods, batches, noise):
            m.zero_grad(set_to_none=False)
            m(*fields(b), *x).backward()

    n = int(exps[0].cfg.env_args["n_pistons"])
    wide_over = {**overrides, "seed": 0, "env_args.n_pistons": n * k}
    wide_over.update({key: _repeated(exps[0].cfg.get(key), n, k) for key in GROUP_KEYS[alg]})
    wide_exp = make_experiment(n_episodes=episodes, overrides=wide_over, alg=alg, env=env)
    wide_batch = _batch(wide_exp, alg)
    wide_mod, wide_noise = _Loss(wide_exp.learner, type(wide_batch), loss), _noise(wide_exp, wide_batch)

    def wide() -> None:
        wide_mod.zero_grad(set_to_none=False)
        wide_mod(*fields(wide_batch), *wide_noise).backward()

    modes = {"separate": separate, "wide": wide}
    if alg != "qmix":  # the joint update of ``seeds`` with ``replica_update: joint``
        learners_ = [e.learner for e in exps]
        loss_args = [(b, *x) for b, x in zip(batches, noise)]

        def stacked() -> None:
            joint_backward(joint_call(learners_, "critic_loss", loss_args, lambda lrn: lrn.loss_modules())[0],
                           [lrn.critic_weights for lrn in learners_])

        modes["vmap"] = stacked
    return modes


def _pad_time(x: torch.Tensor, max_t: int, limit: int) -> torch.Tensor:
    """Zero-pad axis 1 of an episode-batch field (``max_t`` or ``max_t + 1`` steps) to the limit."""
    target = limit + (x.shape[1] - max_t)
    return torch.nn.functional.pad(x, [0, 0] * (x.dim() - 2) + [0, target - x.shape[1]])


def cpu_ms(fn: Callable[[], None], reps: int) -> float:
    fn()
    times = []
    for _ in range(reps):
        c = time.process_time()
        fn()
        times.append(time.process_time() - c)
    return 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, nargs="+", default=[1, 2, 5])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--only", default=",".join(CASES))
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, 1 thread, {_cpu()}; median process CPU ms over {args.reps} calls, "
          f"modes alternating; ms are per seed")
    print("| case | K | separate | wide | vmap | separate / wide | separate / vmap |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for case in args.only.split(","):
        for k in args.k:
            modes = setup(case, k)
            times: dict[str, list[float]] = {m: [] for m in modes}
            for _ in range(2):
                for m, fn in modes.items():
                    times[m].append(cpu_ms(fn, args.reps) / k)
            t = {m: min(v) for m, v in times.items()}
            vmap_ms = f"{t['vmap']:.2f}" if "vmap" in t else "–"
            vmap_gain = f"{t['separate'] / t['vmap']:.2f}×" if "vmap" in t else "–"
            print(f"| {case} | {k} | {t['separate']:.2f} | {t['wide']:.2f} | {vmap_ms} | "
                  f"{t['separate'] / t['wide']:.2f}× | {vmap_gain} |", flush=True)
    for case in args.only.split(","):
        print(f"- {case}: {CASES[case][4]}")


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            model = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        model = "unknown CPU"
    return f"{model}, {os.cpu_count()} cores"


if __name__ == "__main__":
    main()
