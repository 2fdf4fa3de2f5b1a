# Continuous Pistonball, 15 pistons (SPEC §6, thesis §7.2): JAD3 with the individual and the
# joint actor update, FACMAC, continuous IQL, MADDPG and single-agent TD3, each with the thesis's
# saved configurations (src/config/algs/<alg>.yaml; docs/thesis_configs.md §3), 5 seeds, 100k env steps each.
#   python -m decomarl experiment experiments/pistonball_continuous.yaml --backend slurm --partition cpu
description: >-
  JAD3 (individual and joint actor update), FACMAC, continuous IQL, MADDPG and TD3 on continuous
  Pistonball with 15 pistons, 100k env steps, 5 seeds. The thesis: JAD3 individual optimal in
  under 25k steps, JAD3 joint optimal and stable after 80k, FACMAC 80-90, IQL and MADDPG mostly
  stuck, TD3 learns nothing.
seeds: [0, 1, 2, 3, 4]    # the thesis's saved runs used seeds 0-4
t_max: 100000
backend:
  local: {parallel: 2}
  slurm: {time: "06:00:00", cpus_per_task: 1}
  ray: {num_cpus_per_run: 1}
summary: {threshold: 90}
plots:
  - {metric: test_return_mean, group_by: [config, actor_update]}
steps:
  - {name: jad3_individual, config: jad3, env_config: pistonball_continuous}
  - name: jad3_joint      # configs/pistonball_continuous/jad3/jad3_Q_tot_config.json
    config: jad3
    env_config: pistonball_continuous
    with: {actor_update: joint, target_noise_clip: 0.5}
  - {name: facmac, config: facmac, env_config: pistonball_continuous}
  - {name: iql_continuous, config: iql_continuous, env_config: pistonball_continuous}
  - {name: maddpg, config: maddpg, env_config: pistonball_continuous}
  - {name: td3, config: td3, env_config: pistonball_continuous}
