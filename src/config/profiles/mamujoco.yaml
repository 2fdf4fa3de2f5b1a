# The MaMuJoCo adapter's keys (SPEC §2.2-2.3) with the 8-env schedule (profiles/eight_envs.yaml)
# and 4M steps. Its env_args are MaMuJoCo Ant 2x4 (envs/ant.yaml); the other MaMuJoCo envs set
# their scenario and split.
extends: eight_envs
env: mamujoco             # str | env adapter (registry `envs`)
env_args:                 # dict | passed to the env adapter
  scenario: Ant          # str | MaMuJoCo scenario (Ant, ManySegmentSwimmer, ...)
  agent_conf: 2x4        # str? | AxB: A agents with B segments/limbs each
  agent_obsk: 1          # int? [0, inf) | graph distance of the joints an agent observes
  local_categories: null  # list? | per-agent observation categories (null: the library's)
  global_categories: null # list? | global observation categories (null: the library's)
  add_root_obs: false    # bool | true: the root joint's qpos/qvel (Swimmer: its "sliders") in every observation
  max_episode_steps: 1000  # int [1, inf) | time limit (truncation)
t_max: 4000000
buffer_size: 1000000   # transitions (the MaMuJoCo methods all use transition buffers)
