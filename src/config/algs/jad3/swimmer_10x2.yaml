# JAD3 on ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3): two actors and two critics, one for the
# first agent (next to the passive head segment) and one shared by the other nine.
actor_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
critic_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
