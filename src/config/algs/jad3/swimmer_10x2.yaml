# JAD3 on ManyAgent Swimmer 10x2 (SPEC §6, thesis §7.3): two actors and two critics, one for the
# first agent (next to the passive head segment) and one shared by the other nine.
actor_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
critic_groups: [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
# τ = 0.001 as on 2x2 (see algs/jad3/swimmer.yaml); docs/results.md has runs with both.
target_tau: 0.001
# The method's settings as on the other MuJoCo envs here, not its continuous-Pistonball defaults (algs/jad3.yaml).
# The thesis's own swimmer_10x2 settings: docs/thesis_configs.md §8.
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
exploration_clock: episode   # the count at each round's start, as the saved configuration (increase_step_counter: false)
