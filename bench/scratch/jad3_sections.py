import sys, time, torch, collections
sys.path.insert(0, "bench")
from continuous_training import experiment
import torch.nn.functional as F
torch.set_num_threads(int(__import__("os").environ.get("NT", "1")))
alg = sys.argv[1] if len(sys.argv) > 1 else "jad3"
env = sys.argv[2] if len(sys.argv) > 2 else "pistonball_continuous"
exp = experiment(alg, env, {})
L = exp.learner
while exp.buffer.size < 1000:
    chunk, _ = exp.runner.run(); exp.buffer.insert(chunk)
T = collections.defaultdict(float)
def tick(name, t0):
    t = time.perf_counter(); T[name] += t - t0; return t
n = 300
BS = int(sys.argv[3]) if len(sys.argv) > 3 else 100
for it in range(n + 20):
    if it == 20: T.clear()
    t = time.perf_counter()
    batch = exp.buffer.sample(BS); t = tick("sample", t)
    y = L.critic_target(batch, 0); t = tick("target", t)
    q = L.mix(L.mixer, L.q_agents(L.critic, batch.obs, batch.actions), batch.state); t = tick("critic fwd", t)
    loss = F.mse_loss(q[:, 0], y) + F.mse_loss(q[:, 1], y); t = tick("loss", t)
    L.critic_weights.zero_grad(); loss.backward(); t = tick("critic bwd", t)
    L.critic_weights.clip_grad_norm_(500); t = tick("critic clip", t)
    L.critic_optimiser.step(); t = tick("critic adam", t)
    a = -L.actor_objective(batch)[0].mean(); t = tick("actor fwd", t)
    L.actor_weights.zero_grad(); a.backward(inputs=L.actor_params); t = tick("actor bwd", t)
    L.actor_weights.clip_grad_norm_(500); t = tick("actor clip", t)
    L.actor_optimiser.step(); t = tick("actor adam", t)
    L.update_targets(); t = tick("targets", t)
tot = sum(T.values())
for k, v in T.items(): print(f"{k:12s} {v/n*1e3:6.2f} ms")
print(f"total        {tot/n*1e3:6.2f} ms")
