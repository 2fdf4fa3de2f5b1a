# FACMAC on ManyAgent Swimmer 2x2. τ = 0.001, not the thesis's 0.005: with 0.005 and 1,000
# updates per 8,000-step round the mixed critic diverges here (Q_tot to 4e4 in 100k steps);
# docs/results.md has the checks.
target_tau: 0.001
# The method's settings as on the other MuJoCo envs here, not its continuous-Pistonball defaults (algs/facmac.yaml).
# The thesis's own swimmer settings: docs/thesis_configs.md §7.
critic_lr: 0.001
learning_starts: 0
mixer_args:
  hypernet_embed: 64
  hypernet_layers: 1
sigma_schedule: zero
start_steps: 0
