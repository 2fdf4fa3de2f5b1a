# FACMAC on ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3) as its saved configuration
# (configs/manyagent_swimmer_2x2/facmac_config.json; docs/thesis_configs.md §7.2): shared actor and
# critic, lr 1e-3 / 1e-3, gradient clips 0.5, mixer 32 with 2 × 32 hypernetworks, σ 0.5 -> 0.05
# from step 0 over t_max + 10,000, 10,000 uniform start steps and no update before, buffer 500k.
# The 8-env rows are in envs/swimmer.yaml.
critic_lr: 0.001
actor_grad_norm_clip: 0.5
critic_grad_norm_clip: 0.5
sigma_start: 0.5
start_steps: 10000
learning_starts: 10000
# τ 0.001, not the thesis's 0.005: with 0.005 the mixed critic diverges here even with the rest of
# the saved configuration (Q_tot ≈ 850 by 120k steps (the true Q a few units); docs/results.md §3).
target_tau: 0.001
