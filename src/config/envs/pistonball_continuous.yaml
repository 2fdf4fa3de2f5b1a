# Continuous Pistonball, 15 pistons, each action in [-1, 1] (SPEC §2.1; thesis §7.2).
env: pistonball           # str | env adapter (registry `envs`)
env_args:                 # dict | passed to the env adapter
  n_pistons: 15           # int [2, inf) | pistons (agents)
  time_penalty: -0.25     # float | reward every step but the one that ends the episode
  time_penalty_on_end: false  # bool | add time_penalty on the step that gets the ball to the wall too (PettingZoo and the thesis: no)
  continuous: true        # bool | actions in [-1, 1] instead of discrete choices
  n_actions: 2            # int [2, 3] | discrete choices (ignored when continuous)
  max_cycles: 125         # int [1, inf) | steps per episode at most
  random_drop: true       # bool | random ball start position
  random_rotate: true     # bool | random ball start spin
  ball_mass: 0.75         # float (0, inf) | ball mass
  ball_friction: 0.3      # float [0, inf) | ball friction
  ball_elasticity: 1.5    # float [0, inf) | ball elasticity
t_max: 100000
test_interval: 5000
log_interval: 5000
buffer_size: 100000
