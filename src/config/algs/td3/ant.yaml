# td3 on ant: the method's settings as on the other MuJoCo envs here, not its
# continuous-Pistonball defaults (algs/td3.yaml). The thesis's own: docs/thesis_configs.md §9.
actor_hidden_dim: 256
batch_size: 100
buffer_size: 1000000
critic_hidden_dim: 256
learning_starts: 0
policy_delay_first: false
sigma_finish: 0.05
sigma_schedule: zero
start_steps: 0
target_sigma_finish: 0.2
target_sigma_start: 0.2
