# TD3 on the single-agent view of ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3, where it learns
# nothing) as its saved configuration (configs/manyagent_swimmer_10x2/td3_config.json;
# docs/thesis_configs.md §8.3): one env, one update per step, γ 0.9999, 128 units, batch 256,
# buffer 1M, 10,000 uniform start steps (whole episodes) and no update before, σ 0.2 -> 0.15 and
# target σ 0.2 -> 0.15 (clipped at 0.5) from step 0 over t_max + 10,000, gradient clips 500, actor
# and targets at critic updates 1, 3, 5, ...
extends: swimmer   # algs/td3/swimmer.yaml: one env, γ 0.9999, batch 256, buffer 1M, the schedules' shapes
actor_hidden_dim: 128
critic_hidden_dim: 128
start_steps: 10000
learning_starts: 10000
sigma_start: 0.2
sigma_finish: 0.15
target_sigma_start: 0.2
target_sigma_finish: 0.15
actor_grad_norm_clip: 500.0
critic_grad_norm_clip: 500.0
exploration_clock: episode   # the count at each round's start, as the saved configuration (increase_step_counter: false)
