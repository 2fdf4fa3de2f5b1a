# Discrete Pistonball, 15 pistons (SPEC §6, thesis §7.1): QMIX, VDN and IQL with the settings of
# the thesis's saved configurations (src/config/algs/{qmix,vdn,iql}.yaml; docs/thesis_configs.md §5),
# 5 seeds, 100k env steps each, tested as those configurations: 25 episodes every 1,000 steps,
# the first seeded with the run's seed and the rest continuing its env.
#   python -m decomarl experiment experiments/pistonball_discrete.yaml --backend local --parallel 2
description: >-
  QMIX, VDN and IQL on discrete Pistonball with 15 pistons, 100k env steps, 5 seeds. The thesis
  finds every run optimal (test return ~95) by about 60k steps.
seeds: [1, 2, 3, 4, 5]
t_max: 100000
with: {test_interval: 1000, log_interval: 1000, test_seed: null, test_seeding: first}
backend:
  local: {parallel: 2}
  slurm: {time: "06:00:00", cpus_per_task: 1}
  ray: {num_cpus_per_run: 1}
summary: {threshold: 90}
plots:
  - {metric: test_return_mean, group_by: [config]}   # config: the alg folder of each run dir
steps:
  - {name: qmix, config: qmix, env_config: pistonball}
  - {name: vdn, config: vdn, env_config: pistonball}
  - {name: iql, config: iql, env_config: pistonball}
