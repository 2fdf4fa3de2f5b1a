# Continuous Pistonball, 15 pistons, each action in [-1, 1] (SPEC §2.1; thesis §7.2).
env: pistonball           # str | env adapter (registry `envs`)
env_args:                 # dict | passed to the env adapter
  n_pistons: 15           # int [2, inf) | pistons (agents)
  time_penalty: -0.25     # float | reward every step but the one that ends the episode
  time_penalty_on_end: false  # bool | add time_penalty on the step that gets the ball to the wall too (PettingZoo and the thesis: no)
  flag4_reference: body    # {body, top} | flag 4 compares the ball's bottom with: body: the piston body's position, 5 px below its top (the thesis's wrapper); top: the piston's top edge
  continuous: true        # bool | actions in [-1, 1] instead of discrete choices
  n_actions: 2            # int [2, 3] | discrete choices (ignored when continuous)
  max_cycles: 125         # int [1, inf) | steps per episode at most
  random_drop: true       # bool | random ball start position
  random_rotate: true     # bool | random ball start spin
  ball_mass: 0.75         # float (0, inf) | ball mass
  ball_friction: 0.3      # float [0, inf) | ball friction
  ball_elasticity: 1.5    # float [0, inf) | ball elasticity
# As every continuous-Pistonball run of the thesis (its saved configurations, docs/thesis_configs.md
# §3): all updates after each finished episode (L + 1 of them after an episode that terminated at
# L, 125 after a full one), tests of 25 episodes every 1,000 steps on the run's own seed, only the
# first test episode seeded.
t_max: 100000
test_interval: 1000
log_interval: 1000
test_seed: null
test_seeding: first
update_schedule: episode
extra_update_on_termination: true
buffer_size: 100000
