# facmac on ant: the method's settings as on the other MuJoCo envs here, not its
# continuous-Pistonball defaults (algs/facmac.yaml). The thesis's own: docs/thesis_configs.md §9.
critic_lr: 0.001
learning_starts: 0
mixer_args:
  hypernet_embed: 64
  hypernet_layers: 1
sigma_schedule: zero
start_steps: 0
