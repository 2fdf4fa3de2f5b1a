# MaMuJoCo Ant 2x4 (SPEC §2.3): two agents, two legs each; episodes end when the torso
# leaves the healthy range (terminated) or at the time limit (truncated).
env: mamujoco             # str | env adapter (registry `envs`)
env_args:                 # dict | passed to the env adapter
  scenario: Ant          # str | MaMuJoCo scenario (Ant, ManySegmentSwimmer, ...)
  agent_conf: 2x4        # str? | AxB: A agents with B segments/limbs each
  agent_obsk: 1          # int? [0, inf) | graph distance of the joints an agent observes
  local_categories: null  # list? | per-agent observation categories (null: the library's)
  global_categories: null # list? | global observation categories (null: the library's)
  add_root_obs: false    # bool | true: the root joint's qpos/qvel in every observation
  max_episode_steps: 1000  # int [1, inf) | time limit (truncation)
t_max: 4000000
batch_size_run: 8
updates_per_round: 1000
test_interval: 40000
test_nepisode: 10
log_interval: 40000
save_model_interval: 500000
buffer_size: 1000000
