# Decompose or not (SPEC §2.4): a single-agent Gymnasium MuJoCo task trained as one agent (TD3 on
# the single-agent view) and split among agents (JAD3 and FACMAC) by the robot's limbs
# (env_args.partition=auto, docs/partitions.md) and one action dim per agent (per_dim). Every run
# has the same networks (256 units), batch, buffer, learning rates, start steps and env-step
# budget; only the method and the partition differ. TD3 runs on partition 1 (the whole action as
# one agent), which is the env's own action vector. Pick the robot on the command line:
#   python -m decomarl experiment experiments/decompose.yaml --seeds 1 2 3 with env_args.id=Walker2d-v5 t_max=300000
# The figure (<out>/decompose.png) draws each variant's mean test return with a ±1 std band.
description: >-
  TD3 on the single-agent view against JAD3 and FACMAC on the robot's limbs (partition auto) and
  on one action dim per agent (per_dim), same networks and budget; does splitting the action help?
seeds: [1, 2, 3, 4, 5]
t_max: 300000
with:
  env_args.id: HalfCheetah-v5
  actor_hidden_dim: 256
  critic_hidden_dim: 256
  batch_size: 256
  buffer_size: 1000000
  actor_lr: 0.001
  critic_lr: 0.001
  start_steps: 10000
  learning_starts: 10000
  test_interval: 10000
  test_nepisode: 5
  log_interval: 10000
  save_model_interval: 100000
backend:
  local: {parallel: 2}
  slurm: {time: "24:00:00", cpus_per_task: 1}
  ray: {num_cpus_per_run: 1}
summary: {group_by: [env_args.id, env_args.partition]}
plots:
  - {name: decompose, metric: test_return_mean, group_by: [config, env_args.partition]}
steps:
  - {name: td3, config: td3, env_config: gym_split, with: {env_args.partition: 1}}
  - {name: jad3_auto, config: jad3, env_config: gym_split, with: {env_args.partition: auto}}
  - {name: jad3_per_dim, config: jad3, env_config: gym_split, with: {env_args.partition: per_dim}}
  - {name: facmac_auto, config: facmac, env_config: gym_split, with: {env_args.partition: auto}}
  - {name: facmac_per_dim, config: facmac, env_config: gym_split, with: {env_args.partition: per_dim}}
