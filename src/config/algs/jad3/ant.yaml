# jad3 on ant: the method's settings as on the other MuJoCo envs here, not its
# continuous-Pistonball defaults (algs/jad3.yaml). The thesis's own: docs/thesis_configs.md §9.
actor_lr: 0.001
actor_optimizer_epsilon: null
buffer_size: 1000000
critic_optimizer_epsilon: null
learning_starts: 0
mixer_args:
  hypernet_embed: 64
  hypernet_layers: 1
policy_delay: 1
policy_delay_first: false
sigma_schedule: zero
start_steps: 0
