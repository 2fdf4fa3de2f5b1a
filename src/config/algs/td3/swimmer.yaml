# TD3 on the single-agent view of ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3) as the saved
# configuration of the thesis's ~460 run (configs/manyagent_swimmer_2x2/td3/
# td3_1M_big_gamma_config.json; docs/thesis_configs.md §7.5): one env, one update per step,
# γ 0.9999, 256 units, batch 256, buffer 1M, 25,000 uniform start steps and no update before, σ
# 0.5 -> 0.05 and target σ 0.5 -> 0.05 (clipped at 0.5) from step 0 over t_max + 25,000,
# gradient clips 0.5, actor and targets at critic updates 1, 3, 5, ...
gamma: 0.9999
batch_size_run: 1
train_seeding: once      # one env, seeded once (only the thesis's 8-env runs reseed every episode)
test_nepisode: 10        # one env: 10 test episodes, only the first seeded (with the run's seed)
test_seeding: first
updates_per_round: 0
t_max: 1000000
actor_hidden_dim: 256
critic_hidden_dim: 256
buffer_size: 1000000
start_steps: 25000
learning_starts: 25000
sigma_start: 0.5
sigma_finish: 0.05
target_sigma_finish: 0.05
exploration_clock: step   # the count at each env step (the 2x2 configurations' counter)
