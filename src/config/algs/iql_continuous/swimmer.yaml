# iql_continuous on swimmer: the method's settings as on the other MuJoCo envs here, not its
# continuous-Pistonball defaults (algs/iql_continuous.yaml). The thesis's own: docs/thesis_configs.md §7.
actor_lr: 0.001
buffer_size: 1000000
learning_starts: 0
sigma_schedule: zero
start_steps: 0
