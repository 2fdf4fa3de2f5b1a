# JAD3 on ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3): two actors and two critics, one for the
# first agent (next to the passive head segment) and one shared by the other nine.
actor_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
critic_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
# τ = 0.001 as on 2x2 (see algs/jad3/swimmer.yaml); docs/results.md has runs with both.
target_tau: 0.001
