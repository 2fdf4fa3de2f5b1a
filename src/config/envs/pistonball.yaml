# Discrete Pistonball, 15 pistons, flag observations (SPEC §2.1; thesis §4.1).
env: pistonball           # str | env adapter (registry `envs`)
env_args:                 # dict | passed to the env adapter
  n_pistons: 15           # int [2, inf) | pistons (agents)
  time_penalty: -0.25     # float | reward every step but the one that ends the episode
  time_penalty_on_end: false  # bool | add time_penalty on the step that gets the ball to the wall too (PettingZoo and the thesis: no)
  flag4_reference: body    # {body, top} | flag 4 compares the ball's bottom with: body: the piston body's position, 5 px below its top (the thesis's wrapper); top: the piston's top edge
  continuous: false        # bool | actions in [-1, 1] instead of discrete choices
  n_actions: 2            # int [2, 3] | 2: down, up (the thesis); 3: down, stay, up (ignored when continuous)
  max_cycles: 125         # int [1, inf) | steps per episode at most
  random_drop: true       # bool | random ball start position
  random_rotate: true     # bool | random ball start spin
  ball_mass: 0.75         # float (0, inf) | ball mass
  ball_friction: 0.3      # float [0, inf) | ball friction
  ball_elasticity: 1.5    # float [0, inf) | ball elasticity
