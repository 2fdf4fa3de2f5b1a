# JAD3 on ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3) as the saved configuration of figure 48's
# individual update (configs/manyagent_swimmer_10x2/jad3/two_actors_and_critics/
# jad3_Q_a_two_actors_and_critics_config.json; docs/thesis_configs.md §8.1): two actors and two
# critics, one for the first agent (next to the passive head segment) and one shared by the other
# nine; lr 1e-3 / 1e-3, Adam ε 1e-8, gradient clips 0.5, mixer 32 with 2 × 32 hypernetworks, σ 0.5
# -> 0.05 from step 0 over t_max + 10,000, target σ 0.25 -> 0.05 over 4,000,000 critic updates
# clipped at 0.5, 10,000 uniform start steps (whole rounds) and no update before, buffer 500k,
# τ 0.005, no policy delay. The 8-env rows are in envs/swimmer_10x2.yaml.
extends: swimmer   # algs/jad3/swimmer.yaml: the rest of the saved configuration is the same
actor_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
critic_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
actor_lr: 0.001
target_sigma_start: 0.25
target_sigma_clock: critic_updates
target_sigma_anneal_time: 4000000
exploration_clock: episode   # the count at each round's start, as the saved configuration (increase_step_counter: false)
