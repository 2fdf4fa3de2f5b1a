# FACMAC on ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3): two actors (the first agent / the
# other nine) and one shared critic.
actor_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
# τ = 0.001 as on 2x2 (see algs/facmac/swimmer.yaml): with 0.005 Q_tot reached 1e6 in 100k steps.
target_tau: 0.001
# The method's settings as on the other MuJoCo envs here, not its continuous-Pistonball defaults (algs/facmac.yaml).
# The thesis's own swimmer_10x2 settings: docs/thesis_configs.md §8.
critic_lr: 0.001
learning_starts: 0
mixer_args:
  hypernet_embed: 64
  hypernet_layers: 1
sigma_schedule: zero
start_steps: 0
