# Ant direction experiment (SPEC §2.3, thesis §7.5): MaMuJoCo Ant 2x4 with a direction flag at the
# end of every observation and of the state (1 right, 0 left); episodes alternate right / left;
# on left episodes the agents see and drive the robot turned by 180° (rotate). Evaluate without
# the rotation with `env_args.rotate=False`; test without it while training with it (as the
# thesis's test episodes, which also negate the whole reward on left ones):
# `with test_env_args.rotate=False test_env_args.left_reward=whole`. As the thesis ran it (configs/ant/*.json of its
# repository): agent_obsk 0, each agent its own hinges' qpos/qvel plus the torso's velocities,
# one env, 1M steps.
env: ant_direction        # str | env adapter (registry `envs`)
env_args:                 # dict | passed to the env adapter
  agent_conf: 2x4        # {2x4, 2x4d, 4x2} | 2x4: legs 1, 2 and 3, 4; 2x4d: legs 1, 4 and 2, 3; 4x2: one leg each
  agent_obsk: 0          # int? [0, inf) | graph distance of the joints an agent observes; null: the whole state
  local_categories: [[qpos, qvel]]  # list? | categories per graph distance (qpos, qvel, qfrc_actuator, cfrc_ext, cvel); null: the library's
  global_categories: [qvel]  # list? | torso categories in every observation (qpos, qvel); null: both
  add_root_obs: false    # bool | true: the torso's qpos (without x/y) and qvel in every observation
  max_episode_steps: 1000  # int [1, inf) | time limit (truncation)
  direction: alternate   # {alternate, right, left} | alternate: even episodes right, odd left (a seeded reset numbers its episode with the seed)
  episode_numbering: seed  # {seed, count} | alternate: seed: a seeded reset numbers its episode with the seed, unseeded ones count on; count: each env counts its resets from 0 whatever the seed (the thesis's env)
  first_direction: right  # {right, left} | alternate: the way even-numbered episodes go (the thesis's env: left)
  rotate: true           # bool | left episodes: the agents see and drive the robot turned by 180°; false: the robot as it is, rewarded for walking to -x
  left_reward: forward   # {forward, whole} | a left episode without the rotation: forward: the forward term rewards walking to -x; whole: the whole reward is negated (the thesis's test episodes)
  mirror: exact          # {exact, thesis} | the turned robot: exact (hinge signs follow their axes) or the thesis's relabelling (no signs, quaternion q·z180)
t_max: 1000000
test_interval: 20000
save_model_interval: 100000
buffer_size: 1000000
extra_update_on_termination: true   # L + 1 updates after an episode that terminated at L (the thesis's Ant files)
