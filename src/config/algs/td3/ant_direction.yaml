# TD3 on the Ant direction experiment as the thesis ran it (configs/ant/td3_config.json of its
# repository): batch 256, 10k uniform start steps before the first update, σ 0.2 -> 0.1 (the rest
# is algs/td3.yaml).
start_steps: 10000
learning_starts: 10000
sigma_finish: 0.1
# 256 units, target noise σ constant 0.2, buffer 1M, σ decays from step 0 over t_max + start
# steps, 20 test episodes (docs/thesis_configs.md §9)
actor_hidden_dim: 256
critic_hidden_dim: 256
target_sigma_start: 0.2
target_sigma_finish: 0.2
buffer_size: 1000000
test_nepisode: 20
