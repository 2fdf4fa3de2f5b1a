import sys, time, torch
sys.path.insert(0, "bench")
from continuous_training import experiment
from torch.profiler import profile, ProfilerActivity
torch.set_num_threads(1)
alg = sys.argv[1] if len(sys.argv) > 1 else "jad3"
env = sys.argv[2] if len(sys.argv) > 2 else "pistonball_continuous"
exp = experiment(alg, env, {})
while exp.buffer.size < 1000:
    chunk, _ = exp.runner.run(); exp.buffer.insert(chunk)
for _ in range(20): exp.learner.train(exp.buffer.sample(100), 0)
n = 300
t = time.perf_counter()
for _ in range(n): exp.learner.train(exp.buffer.sample(100), 0)
dt = (time.perf_counter() - t) / n
t = time.perf_counter()
for _ in range(n): exp.buffer.sample(100)
ds = (time.perf_counter() - t) / n
print(f"{alg} {env}: {dt*1e3:.2f} ms/update (sample {ds*1e3:.2f} ms)")
if "--prof" in sys.argv:
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(20): exp.learner.train(exp.buffer.sample(100), 0)
    ka = prof.key_averages()
    tot = sum(k.count for k in ka if not k.key.startswith("autograd::") ) / 20
    print("ops per update (all levels)", tot)
    print(ka.table(sort_by="self_cpu_time_total", row_limit=30, max_name_column_width=45))
exp.close()
