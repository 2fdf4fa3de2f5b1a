"""QMIX on 15-piston Pistonball: collection, learner and whole-loop throughput.

Builds the real Trainer (decomarl.training.trainer.Trainer) from the qmix/pistonball configs, then runs
the training loop of Trainer.train() by hand (episode -> insert -> one update per episode, test
phases every test_interval) and times each piece. Afterwards it times isolated learner updates on
batches of full-length episodes, split into the learner's stages.

    python bench/qmix_training.py --t-max 20000 --updates 30 --threads 1
"""
from __future__ import annotations

import argparse
import time
from collections import defaultdict

import torch


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--t-max", type=int, default=20000)
    p.add_argument("--updates", type=int, default=30, help="isolated learner updates to time")
    p.add_argument("--threads", type=int, default=1, help="torch_threads")
    p.add_argument("--no-tests", action="store_true", help="skip the test phases in the loop")
    p.add_argument("--set", nargs="*", default=[], help="extra overrides key=value (yaml values)")
    args = p.parse_args()

    import yaml
    from decomarl.config.loader import build_config
    from decomarl.config.view import FrozenConfig
    from decomarl.learners import q_learner as ql_mod
    from decomarl.registry import load_components
    from decomarl.training.trainer import Trainer
    from decomarl.records.logging import Logger, console_logger

    overrides = {"seed": 0, "t_max": args.t_max, "use_tensorboard": False, "use_tqdm": False,
                 "save_model": False, "torch_threads": args.threads}
    for kv in args.set:
        k, v = kv.split("=", 1)
        overrides[k] = yaml.safe_load(v)
    cfg = build_config("qmix", "pistonball", overrides)
    load_components(cfg.get("plugins") or [])
    cfg = FrozenConfig(cfg)
    exp = Trainer(cfg, Logger(console_logger(), None, None), None)
    runner, buffer, learner = exp.runner, exp.buffer, exp.learner
    bs = int(cfg.batch_size)
    import os
    print(f"load avg {os.getloadavg()[0]:.2f}; torch {torch.__version__}, threads {torch.get_num_threads()}, n_pistons {cfg.env_args['n_pistons']}, "
          f"batch {bs}, hidden {cfg.hidden_dim}, t_max {cfg.t_max}")

    # --- the training loop, timed piece by piece --------------------------------------------
    tm = defaultdict(float)
    test_steps = n_upd = 0
    last_test = runner.t_env
    t_loop = time.perf_counter()
    while runner.t_env < cfg.t_max:
        t0 = time.perf_counter()
        episode, _ = runner.run(test_mode=False)
        t1 = time.perf_counter()
        buffer.insert(episode)
        t2 = time.perf_counter()
        tm["collect"] += t1 - t0
        tm["insert"] += t2 - t1
        if buffer.can_sample(bs):
            batch = buffer.sample(bs)
            t3 = time.perf_counter()
            learner.train(batch, runner.t_env)
            t4 = time.perf_counter()
            tm["sample"] += t3 - t2
            tm["train"] += t4 - t3
            n_upd += 1
        if not args.no_tests and runner.t_env - last_test >= cfg.test_interval:
            last_test = runner.t_env
            t5 = time.perf_counter()
            stats = runner.run_tests()
            tm["test"] += time.perf_counter() - t5
            test_steps += int(round(stats["test_ep_length_mean"] * int(cfg.test_nepisode)))
    wall = time.perf_counter() - t_loop
    steps = runner.t_env
    print(f"\n== whole loop: {steps} env steps, {runner.episodes} episodes, {n_upd} updates in {wall:.1f} s")
    print(f"whole-loop env steps/s            {steps / wall:9.1f}")
    print(f"whole-loop updates/s              {n_upd / wall:9.2f}")
    print(f"collection env steps/s (runner.run, training episodes) {steps / tm['collect']:9.1f}")
    if tm["test"]:
        print(f"test-episode env steps/s          {test_steps / tm['test']:9.1f}")
    print(f"learner.train ms/update in loop   {1e3 * tm['train'] / max(n_upd, 1):9.1f}")
    for k in ("collect", "insert", "sample", "train", "test"):
        print(f"  time share {k:8s} {tm[k]:7.2f} s  {100 * tm[k] / wall:5.1f} %")

    # --- isolated learner updates, split into stages ------------------------------------
    st = defaultdict(float)

    def timed(name, fn):
        def wrapper(*a, **k):
            t = time.perf_counter()
            out = fn(*a, **k)
            st[name] += time.perf_counter() - t
            return out
        return wrapper

    learner.mac.q_sequence = timed("fwd online q_sequence", learner.mac.q_sequence)
    learner.target_mac.q_sequence = timed("fwd target q_sequence", learner.target_mac.q_sequence)
    learner.mixer.forward = timed("fwd online mixer", learner.mixer.forward)
    learner.target_mixer.forward = timed("fwd target mixer", learner.target_mixer.forward)

    def grad_step(optimiser, params, loss, clip):
        t = time.perf_counter()
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        t1 = time.perf_counter()
        norm = torch.nn.utils.clip_grad_norm_(params, clip)
        t2 = time.perf_counter()
        optimiser.step()
        t3 = time.perf_counter()
        st["backward"] += t1 - t
        st["clip_grad_norm"] += t2 - t1
        st["adam step"] += t3 - t2
        return float(norm)

    orig = ql_mod.grad_step
    ql_mod.grad_step = grad_step
    batches = [buffer.sample(bs) for _ in range(args.updates)]
    print(f"\n== isolated learner: {args.updates} updates, batch {bs} x T={batches[0].max_t} x "
          f"{runner.info.n_agents} agents")
    learner.train(batches[0], runner.t_env)  # warm-up
    st.clear()
    t0 = time.perf_counter()
    for b in batches:
        learner.train(b, runner.t_env)
    el = time.perf_counter() - t0
    ql_mod.grad_step = orig
    print(f"isolated learner updates/s        {args.updates / el:9.2f}   ({1e3 * el / args.updates:.1f} ms/update)")
    fwd = sum(v for k, v in st.items() if k.startswith("fwd"))
    rest = el - sum(st.values())
    for k, v in list(st.items()) + [("other (inputs, gather, masks, loss, targets)", rest)]:
        print(f"  {k:45s} {1e3 * v / args.updates:7.1f} ms")
    print(f"  forward total (incl. other) {1e3 * (fwd + rest) / args.updates:7.1f} ms, "
          f"backward {1e3 * st['backward'] / args.updates:7.1f} ms, "
          f"clip+adam {1e3 * (st['clip_grad_norm'] + st['adam step']) / args.updates:7.1f} ms")
    exp.close()


if __name__ == "__main__":
    main()
