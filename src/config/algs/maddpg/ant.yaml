# maddpg on ant: the method's settings as on the other MuJoCo envs here, not its
# continuous-Pistonball defaults (algs/maddpg.yaml). The thesis's own: docs/thesis_configs.md §9.
buffer_size: 1000000
learning_starts: 0
sigma_finish: 0.05
sigma_schedule: zero
start_steps: 0
