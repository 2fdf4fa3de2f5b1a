# ManyAgent Swimmer 2x2 (SPEC §2.2): 2 agents x 2 hinges, agent_obsk 0, 1000-step episodes
# ending by time limit only. The thesis ran 8 envs and 1,000 updates per 8,000 steps
# (profiles/mamujoco.yaml).
extends: mamujoco
env_args:
  scenario: ManySegmentSwimmer
  agent_conf: 2x2
  agent_obsk: 0
train_seeding: each_episode   # the thesis's 8-env runs reseed every training env at every episode
# as the thesis's 8-env files (docs/thesis_configs.md §7): 8 test episodes every 20,000 steps, one
# per test env, seeded with the run's seed + i (the training envs' 8 starts), log every 5,000
test_interval: 20000
test_nepisode: 8
test_seed: null
log_interval: 5000
buffer_size: 500000
