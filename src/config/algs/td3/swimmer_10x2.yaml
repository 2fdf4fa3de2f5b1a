# TD3 on the single-agent view of ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3, where it learns
# nothing) as its saved configuration (configs/manyagent_swimmer_10x2/td3_config.json;
# docs/thesis_configs.md §8.3): one env, one update per step, γ 0.9999, 128 units, batch 256,
# buffer 1M, 10,000 uniform start steps (whole episodes) and no update before, σ 0.2 -> 0.15 and
# target σ 0.2 -> 0.15 (clipped at 0.5) from step 0 over t_max + 10,000, gradient clips 500, actor
# and targets at critic updates 1, 3, 5, ...
gamma: 0.9999
batch_size_run: 1
train_seeding: once      # one env, seeded once (only the thesis's 8-env runs reseed every episode)
test_nepisode: 10        # one env: 10 test episodes, only the first seeded (with the run's seed)
test_seeding: first
updates_per_round: 0
t_max: 1000000
actor_hidden_dim: 128
critic_hidden_dim: 128
batch_size: 256
buffer_size: 1000000
start_steps: 10000
learning_starts: 10000
sigma_start: 0.2
sigma_finish: 0.15
sigma_schedule: zero_plus_start
sigma_anneal_time: 0
target_sigma_start: 0.2
target_sigma_finish: 0.15
actor_grad_norm_clip: 500.0
critic_grad_norm_clip: 500.0
policy_delay_first: true
exploration_clock: episode   # the count at each round's start, as the saved configuration (increase_step_counter: false)
