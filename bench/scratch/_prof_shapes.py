"""Scratch: profiler grouped by input shapes for the learner update."""
import os, sys
import torch
from torch.profiler import ProfilerActivity, profile
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from _common import full_length_batch, make_experiment
exp = make_experiment(1)
batch = full_length_batch(exp)
for _ in range(2):
    exp.learner.train(batch, 0)
with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
    for _ in range(3):
        exp.learner.train(batch, 0)
print(prof.key_averages(group_by_input_shape=True).table(sort_by="self_cpu_time_total", row_limit=30, max_name_column_width=22, max_shapes_column_width=70))
