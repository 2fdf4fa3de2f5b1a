# ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3): JAD3 with two actors and two critics (the first
# agent / the other nine: src/config/algs/jad3/swimmer_10x2.yaml) and FACMAC with two actors and a
# shared critic, 4M env steps with 8 envs and 1,000 updates per 8,000 steps, 5 seeds.
#   python -m decomarl experiment experiments/swimmer_10x2.yaml --backend slurm --partition cpu
description: >-
  JAD3 and FACMAC on ManyAgent Swimmer 10x2, 4M env steps (8 envs, 1,000 updates per 8,000
  steps), 5 seeds. The thesis: JAD3 a mean of 400 by 2M and ~500 at the end, FACMAC ~500.
  Gymnasium-Robotics' Swimmer returns are not the thesis's: compare the methods with each other.
seeds: [1, 2, 3, 4, 5]
t_max: 4000000
backend:
  local: {parallel: 2}
  slurm: {time: "48:00:00", cpus_per_task: 1}
  ray: {num_cpus_per_run: 1}
summary: {threshold: [200, 400, 500]}
plots:
  - {metric: test_return_mean, group_by: [config]}
steps:
  - {name: jad3, config: jad3, env_config: swimmer_10x2}
  - {name: facmac, config: facmac, env_config: swimmer_10x2}
