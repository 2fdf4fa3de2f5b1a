# Continuous Pistonball, 15 pistons, each action in [-1, 1] (SPEC §2.1; thesis §7.2).
env: pistonball
env_args:
  n_pistons: 15
  time_penalty: -0.25
  continuous: true
  n_actions: 2           # ignored when continuous
  max_cycles: 125
  random_drop: true
  random_rotate: true
  ball_mass: 0.75
  ball_friction: 0.3
  ball_elasticity: 1.5
t_max: 100000
test_interval: 5000
log_interval: 5000
buffer_size: 100000
