"""How far each learner's update is from its arithmetic floor.

For each case, a real Trainer (the method's config files, the env named) is built, its buffer
filled with exploration data, and one update (``learner.train``) on a batch of the config's size
is:

* counted: the FLOPs of its forward and backward passes (averaged over one ``policy_delay``
  cycle of updates, so that the delayed actor step counts as often as it runs), by
  ``torch.utils.flop_counter``, on
  an eager twin of the learner (``compile: false``, the same maths; the counter cannot look
  inside a compiled graph) (matrix products, batched matrix products, convolutions and attention; element-wise work and
  the optimiser are not counted: they are a small share at these sizes, and the floor is a lower
  bound);
* counted: the aten ops one update dispatches on that eager twin (a ``TorchDispatchMode``
  counter, views included, averaged over the same cycle): the per-op overhead that small
  networks pay, a number that does not depend on how loaded the machine is;
* timed: the median wall-clock and process-CPU ms over ``--reps`` updates after ``--warm`` ones
  (the config's ``compile`` setting, one torch thread unless ``--threads``);
* compared with the floor: FLOPs / the machine's matrix-product rate, measured here first with
  one float32 ``(M, K) @ (K, N)`` product of 256-sized operands (``--peak-size``), the best of
  several repeats.

    python bench/floor.py [--cases qmix iql transf_qmix td3 jad3_pistonball jad3_swimmer_10x2]
                          [--reps 20] [--warm 5] [--threads 1] [--markdown] [--no-timing]

``--no-timing``: the counts alone (GFLOP and aten ops), which a busy machine does not change.

A case is ``name: (alg, env-config, overrides)`` in ``CASES``; the overrides fix what the bench
needs (no checkpoints, no TensorBoard) and nothing of the method's maths.
"""
from __future__ import annotations

import argparse
import logging
import statistics
import time
from dataclasses import dataclass
from typing import Any

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode

QUIET = {"use_tensorboard": False, "use_tqdm": False, "save_model": False, "seed": 0}

# name: (alg, env-config, overrides, what the case is)
CASES: dict[str, tuple[str, str, dict[str, Any], str]] = {
    "qmix": ("qmix", "pistonball", {}, "QMIX, discrete Pistonball 15, GRU 64"),
    "iql": ("iql", "pistonball", {}, "IQL, discrete Pistonball 15, GRU 256"),
    "transf_qmix": ("transf_qmix", "pistonball", {}, "TransfQMIX, discrete Pistonball 15"),
    "td3": ("td3", "swimmer", {}, "TD3, Swimmer 2x2 as one agent, 256-256, batch 256"),
    "jad3_pistonball": ("jad3", "pistonball_continuous", {}, "JAD3, continuous Pistonball 15"),
    "jad3_swimmer_10x2": ("jad3", "swimmer_10x2", {}, "JAD3, Swimmer 10x2, two actor and critic groups"),
}


@dataclass
class Row:
    case: str
    what: str
    batch: str
    gflop: float
    ops: float
    wall_ms: float
    cpu_ms: float
    floor_ms: float

    @property
    def ratio(self) -> float:
        return self.wall_ms / self.floor_ms


class OpCounter(TorchDispatchMode):
    """Counts the aten ops dispatched inside it (``n``)."""

    def __init__(self) -> None:
        super().__init__()
        self.n = 0

    def __torch_dispatch__(self, func: Any, types: Any, args: tuple = (), kwargs: dict | None = None) -> Any:
        self.n += 1
        return func(*args, **(kwargs or {}))


def build(alg: str, env: str, overrides: dict[str, Any], threads: int) -> Any:
    """The Trainer of ``--config=alg --env-config=env with overrides`` (no run dir)."""
    from decomarl.config.loader import build_config
    from decomarl.config.view import FrozenConfig
    from decomarl.registry import load_components
    from decomarl.training.trainer import Trainer
    from decomarl.records.logging import Logger, console_logger

    cfg = build_config(alg, env, {**QUIET, "torch_threads": threads, **overrides})
    load_components(cfg.get("plugins") or [])
    log = console_logger()
    log.setLevel(logging.WARNING)
    return Trainer(FrozenConfig(cfg), Logger(log, None, None), None)


def compiles(alg: str, env: str) -> bool:
    """Whether the method's losses have a ``compile`` switch (the actor-critic learners)."""
    from decomarl.config.loader import build_config

    return "compile" in build_config(alg, env, dict(QUIET))


def fill(exp: Any) -> None:
    """Collect rounds until the buffer serves a batch (and holds a few of them)."""
    need = int(exp.cfg.batch_size)
    while not exp.buffer.can_sample(need) or exp.buffer.size < 2 * need:
        data, _ = exp.runner.run(test_mode=False)
        exp.buffer.insert(data)


def batch_text(exp: Any, batch: Any) -> str:
    size = int(exp.cfg.batch_size)
    max_t = getattr(batch, "max_t", None)
    return f"{size} episodes x {max_t} steps" if max_t is not None else f"{size} transitions"


def count_update(exp: Any, batches: list[Any]) -> tuple[float, float]:
    """FLOPs and aten ops of one update, averaged over ``batches`` consecutive updates (one
    ``policy_delay`` cycle: the critic every update, the actor on one of them), after one
    uncounted cycle (the optimisers' first step builds their state)."""
    for batch in batches:
        exp.learner.train(batch, exp.runner.t_env)
    with FlopCounterMode(display=False) as flops, OpCounter() as ops:
        for batch in batches:
            exp.learner.train(batch, exp.runner.t_env)
    return flops.get_total_flops() / len(batches), ops.n / len(batches)


def time_updates(exp: Any, batches: list[Any], warm: int) -> tuple[float, float]:
    """Median wall and process-CPU ms of one update, over the batches after ``warm`` of them."""
    walls, cpus = [], []
    for i, batch in enumerate(batches):
        w, c = time.perf_counter(), time.process_time()
        exp.learner.train(batch, exp.runner.t_env)
        if i >= warm:
            walls.append(time.perf_counter() - w)
            cpus.append(time.process_time() - c)
    return 1e3 * statistics.median(walls), 1e3 * statistics.median(cpus)


def matmul_rate(size: int, repeats: int = 7) -> float:
    """FLOP/s of one float32 (size, size) @ (size, size) product, the best of ``repeats`` runs."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    n = max(1, int(2e9 / (2 * size ** 3)))  # about 2 GFLOP a run
    best = 0.0
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            torch.mm(a, b)
        best = max(best, n * 2 * size ** 3 / (time.perf_counter() - t))
    return best


def measure(name: str, reps: int, warm: int, threads: int, peak: float) -> Row:
    alg, env, overrides, what = CASES[name]
    eager = build(alg, env, {**overrides, **({"compile": False} if compiles(alg, env) else {})}, threads)
    try:
        fill(eager)
        size, cycle = int(eager.cfg.batch_size), int(eager.cfg.get("policy_delay") or 1)
        batches = [eager.buffer.sample(size) for _ in range(cycle)]
        (flops, ops), batch = count_update(eager, batches), batch_text(eager, batches[0])
    finally:
        eager.close()
    if not reps:
        return Row(name, what, batch, flops / 1e9, ops, float("nan"), float("nan"), 1e3 * flops / peak)
    exp = build(alg, env, overrides, threads)
    try:
        fill(exp)
        size = int(exp.cfg.batch_size)
        wall, cpu = time_updates(exp, [exp.buffer.sample(size) for _ in range(warm + reps)], warm)
        return Row(name, what, batch, flops / 1e9, ops, wall, cpu, 1e3 * flops / peak)
    finally:
        exp.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--reps", type=int, default=20, help="timed updates per case")
    ap.add_argument("--warm", type=int, default=5, help="untimed updates first (compiling happens here)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--peak-size", type=int, default=256, help="operand size of the matrix-product rate")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--no-timing", action="store_true", help="count FLOPs and aten ops only")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    peak = float("nan") if args.no_timing else matmul_rate(args.peak_size)
    if not args.no_timing:
        print(f"matrix-product rate: {peak / 1e9:.1f} GFLOP/s (float32, {args.peak_size}^3, {args.threads} thread(s))")
    rows = [measure(c, 0 if args.no_timing else args.reps, args.warm, args.threads, peak) for c in args.cases]
    head = ["case", "update", "batch", "GFLOP", "aten ops", "floor ms", "wall ms", "CPU ms", "wall / floor"]
    cells = [[r.case, r.what, r.batch, f"{r.gflop:.3f}", f"{r.ops:.0f}", f"{r.floor_ms:.2f}", f"{r.wall_ms:.2f}",
              f"{r.cpu_ms:.2f}", f"{r.ratio:.1f}x"] for r in rows]
    if args.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "|".join("---" if i < 3 else "---:" for i in range(len(head))) + "|")
        for c in cells:
            print("| " + " | ".join(c) + " |")
    else:
        widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)]
        for line in [head, *cells]:
            print("  ".join(v.ljust(w) for v, w in zip(line, widths)))


if __name__ == "__main__":
    main()
