# MaMuJoCo Ant 2x4 (SPEC §2.3): two agents, two legs each; episodes end when the torso
# leaves the healthy range (terminated) or at the time limit (truncated).
env: mamujoco
env_args:
  scenario: Ant
  agent_conf: 2x4
  agent_obsk: 1
  local_categories: null
  global_categories: null
  add_root_obs: false
  max_episode_steps: 1000
t_max: 4000000
batch_size_run: 8
updates_per_round: 1000
test_interval: 40000
test_nepisode: 10
log_interval: 40000
save_model_interval: 500000
buffer_size: 1000000
