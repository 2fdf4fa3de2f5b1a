"""Prototype (not in src): JAD3's target pass on a second Python thread, overlapped with the critic
forward. They are independent (the target needs the batch and the target nets only), and torch
releases the GIL inside ops. Compares, alternating in one process on Pistonball 15 (batch 100):
  seq-1t:  the learner as shipped, torch_threads 1
  seq-2t:  the learner as shipped, torch_threads 2
  ovl-1t:  target on a worker thread, torch_threads 1
and checks that the target computed on the worker thread equals the main thread's.
"""
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import torch
import torch.nn.functional as F

sys.path.insert(0, "bench")
from continuous_training import experiment  # noqa: E402

pool = ThreadPoolExecutor(1)


def overlapped_train(L, batch, t_env):
    fut = pool.submit(L.critic_target, batch, t_env)  # no_grad inside; its own generator
    q = L.mix(L.mixer, L.q_agents(L.critic, batch.obs, batch.actions), batch.state)
    y = fut.result()
    critic_loss = F.mse_loss(q[:, 0], y) + F.mse_loss(q[:, 1], y)
    L.critic_step(critic_loss)
    L.n_critic_updates += 1
    if L.n_critic_updates % L.cfg.policy_delay == 0:
        objective, z = L.actor_objective(batch)
        L.actor_step(L.actor_loss(objective, z))
        L.update_targets()
    L.n_updates += 1
    return critic_loss.item()


exp = experiment("jad3", "pistonball_continuous", {"batch_size_run": 1})
L = exp.learner
while exp.buffer.size < 1000:
    chunk, _ = exp.runner.run()
    exp.buffer.insert(chunk)
b0 = exp.buffer.sample(100)
g = L.generator.get_state()
y_main = L.critic_target(b0, 0)
L.generator.set_state(g)
assert torch.equal(y_main, pool.submit(L.critic_target, b0, 0).result()), "thread target differs"
modes = {"seq-1t": (1, lambda b: L.train(b, 0)), "seq-2t": (2, lambda b: L.train(b, 0)),
         "ovl-1t": (1, lambda b: overlapped_train(L, b, 0))}
res = {m: [] for m in modes}
for _ in range(5):
    for m, (nt, fn) in modes.items():
        torch.set_num_threads(nt)
        for _ in range(20):
            fn(exp.buffer.sample(100))
        t = time.perf_counter()
        for _ in range(150):
            fn(exp.buffer.sample(100))
        res[m].append((time.perf_counter() - t) / 150 * 1e3)
for m, v in res.items():
    v = sorted(v)
    print(f"{m}: median {v[len(v) // 2]:.2f} ms/update (min {v[0]:.2f}, max {v[-1]:.2f})")
exp.close()
