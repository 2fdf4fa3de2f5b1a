# ManyAgent Swimmer 2x2 (SPEC §2.2): 2 agents x 2 hinges, agent_obsk 0, 1000-step episodes
# ending by time limit only. The thesis ran 8 envs and 1,000 updates per 8,000 steps.
env: mamujoco             # str | env adapter (registry `envs`)
env_args:                 # dict | passed to the env adapter
  scenario: ManySegmentSwimmer  # str | MaMuJoCo scenario (Ant, ManySegmentSwimmer, ...)
  agent_conf: 2x2        # str? | AxB: A agents with B segments/limbs each
  agent_obsk: 0          # int? [0, inf) | graph distance of the joints an agent observes
  local_categories: null  # list? | per-agent observation categories (null: the library's)
  global_categories: null # list? | global observation categories (null: the library's)
  add_root_obs: false    # bool | true: the root ("sliders") qpos/qvel in every observation
  max_episode_steps: 1000  # int [1, inf) | time limit (truncation)
t_max: 4000000
batch_size_run: 8
train_seeding: each_episode   # the thesis's 8-env runs reseed every training env at every episode
updates_per_round: 1000
# as the thesis's 8-env files (docs/thesis_configs.md §7): 8 test episodes every 20,000 steps, one
# per test env, seeded with the run's seed + i (the training envs' 8 starts), log every 5,000
test_interval: 20000
test_nepisode: 8
test_seed: null
test_seeding: each
log_interval: 5000
save_model_interval: 500000
buffer_size: 500000
