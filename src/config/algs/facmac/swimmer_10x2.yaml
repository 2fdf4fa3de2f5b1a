# FACMAC on ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3) as its saved configuration
# (configs/manyagent_swimmer_10x2/facmac_config.json; docs/thesis_configs.md §8.2): two actors (the
# first agent / the other nine) and one shared critic, lr 1e-3 / 5e-4, gradient clips 0.5, the
# 1e-3·E[a²] action penalty after tanh, mixer 32 with 2 × 32 hypernetworks, σ 0.5 -> 0.05 from
# step 0 over t_max + 10,000, 10,000 uniform start steps and no update before, buffer 500k.
# The 8-env rows are in envs/swimmer_10x2.yaml.
actor_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
critic_lr: 0.0005
actions_regularization: 0.001
actor_grad_norm_clip: 0.5
critic_grad_norm_clip: 0.5
mixer_args:
  mixing_embed_dim: 32
  hypernet_layers: 2
  hypernet_embed: 32
sigma_start: 0.5
sigma_finish: 0.05
sigma_anneal_time: 0
start_steps: 10000
learning_starts: 10000
buffer_size: 500000
# τ 0.001, not the thesis's 0.005: with 0.005 the mixed critic diverges here (10x2 with earlier
# settings: Q_tot to 1e6 in 100k steps; 2x2 with the saved configuration: Q_tot ≈ 850 by 120k;
# docs/results.md §3).
target_tau: 0.001
