# Continuous IQL on ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3) as its 8-env saved configuration
# (configs/manyagent_swimmer_2x2/iql/iql_4M_steps_config.json, figure 43; docs/thesis_configs.md
# §7.3): one actor per agent, one shared critic, actor lr 1e-3, critic lr 5e-4, gradient clips 0.5,
# σ 0.2 -> 0.05 from step 0 over t_max + 10,000, 10,000 uniform start steps and no update before,
# buffer 500k, τ 0.005. The 8-env rows (tests, seeding, log) are in envs/swimmer.yaml.
actor_groups: individual
actor_lr: 0.001
critic_lr: 0.0005
actor_grad_norm_clip: 0.5
critic_grad_norm_clip: 0.5
start_steps: 10000
learning_starts: 10000
buffer_size: 500000
