# FACMAC on ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3) as its saved configuration
# (configs/manyagent_swimmer_10x2/facmac_config.json; docs/thesis_configs.md §8.2): two actors (the
# first agent / the other nine) and one shared critic, lr 1e-3 / 5e-4, gradient clips 0.5, the
# 1e-3·E[a²] action penalty after tanh, mixer 32 with 2 × 32 hypernetworks, σ 0.5 -> 0.05 from
# step 0 over t_max + 10,000, 10,000 uniform start steps and no update before, buffer 500k.
# The 8-env rows are in envs/swimmer_10x2.yaml.
extends: swimmer   # algs/facmac/swimmer.yaml: the rest of the saved configuration is the same (τ 0.001 included)
actor_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
critic_lr: 0.0005
actions_regularization: 0.001
