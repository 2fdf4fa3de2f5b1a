# ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3): JAD3 (individual actor update, independent
# critics: src/config/algs/jad3/swimmer.yaml) and FACMAC, 4M env steps with 8 envs and 1,000
# updates per 8,000 steps (config/envs/swimmer.yaml), 5 seeds.
#   python -m decomarl experiment experiments/swimmer_2x2.yaml --backend slurm --partition cpu
description: >-
  JAD3 and FACMAC on ManyAgent Swimmer 2x2, 4M env steps (8 envs, 1,000 updates per 8,000
  steps), 5 seeds. The thesis: best MARL policy ~250; every JAD3 run reaches 200 before 2M.
  Gymnasium-Robotics' Swimmer returns are not the thesis's: compare the methods with each other.
seeds: [1, 2, 3, 4, 5]
t_max: 4000000
backend:
  local: {parallel: 2}
  slurm: {time: "24:00:00", cpus_per_task: 1}
  ray: {num_cpus_per_run: 1}
summary: {threshold: [100, 200, 250]}
plots:
  - {metric: test_return_mean, group_by: [config]}
steps:
  - {name: jad3, config: jad3, env_config: swimmer}
  - {name: facmac, config: facmac, env_config: swimmer}
