# Discrete Pistonball, 15 pistons, flag observations (SPEC §2.1; thesis §4.1).
env: pistonball
env_args:
  n_pistons: 15
  time_penalty: -0.25
  continuous: false
  n_actions: 2           # 2: down, up (the thesis); 3: down, stay, up
  max_cycles: 125
  random_drop: true
  random_rotate: true
  ball_mass: 0.75
  ball_friction: 0.3
  ball_elasticity: 1.5
t_max: 100000
test_interval: 5000
log_interval: 5000
