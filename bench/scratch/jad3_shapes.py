import sys, time, torch
sys.path.insert(0, "bench")
from continuous_training import experiment
from torch.profiler import profile, ProfilerActivity
torch.set_num_threads(1)
exp = experiment("jad3", "pistonball_continuous", {})
while exp.buffer.size < 1000:
    chunk, _ = exp.runner.run(); exp.buffer.insert(chunk)
for _ in range(20): exp.learner.train(exp.buffer.sample(100), 0)
with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
    for _ in range(20): exp.learner.train(exp.buffer.sample(100), 0)
ka = prof.key_averages(group_by_input_shape=True)
print(ka.table(sort_by="self_cpu_time_total", row_limit=40, max_name_column_width=30, max_shapes_column_width=70))
print(exp.learner.critic, exp.learner.mixer, exp.mac)
