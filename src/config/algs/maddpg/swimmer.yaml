# MADDPG on ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3) as its 8-env saved configuration
# (configs/manyagent_swimmer_2x2/maddpg/maddpg_4M_steps_config.json, figure 43;
# docs/thesis_configs.md §7.4): shared actor, one central critic (its width is not recorded there:
# 256 as on Pistonball), actor lr 5e-4, critic lr 1e-3, gradient clips 0.5, σ 0.2 -> 0.15 from step
# 0 over t_max + 10,000, no action penalty, 10,000 uniform start steps and no update before, buffer
# 500k, τ 0.005. The 8-env rows (tests, seeding, log) are in envs/swimmer.yaml.
actor_lr: 0.0005
actor_grad_norm_clip: 0.5
critic_grad_norm_clip: 0.5
sigma_start: 0.2
sigma_finish: 0.15
start_steps: 10000
learning_starts: 10000
buffer_size: 500000
