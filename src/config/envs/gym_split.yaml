# Any Gymnasium env with a Box action, its action dims split among agents (SPEC §2.4): by default
# HalfCheetah-v5, one joint per agent (6 agents), every agent seeing the full observation.
# Bounds: equal bounds pass through; bounds that differ between dims make every agent act in
# [-1, 1], mapped to each dim's bounds (src/envs/gym_split.py says more).
env: gym_split  # str | env adapter (registry `envs`): src/envs/gym_split.py
env_args:  # dict | passed to the env adapter
  id: HalfCheetah-v5  # str | Gymnasium env id, made with gymnasium.make(id, **kwargs)
  partition: null  # list? | null: one action dim per agent; else one list of action indices per agent, every index exactly once, e.g. [[0, 1, 2], [3, 4, 5]]
  obs_slices: null  # list? | null: every agent sees the full observation; else one list of observation indices per agent (zero-padded to the longest)
  kwargs: null  # map? | passed to gymnasium.make, e.g. {ctrl_cost_weight: 0.1}
  max_episode_steps: 0  # int [0, inf) | 0: the env's own TimeLimit; N: N steps (a time-limit end is truncated)
  render_mode: ''  # str | '': no rendering; rgb_array: render() gives frames
t_max: 1000000
batch_size_run: 8
updates_per_round: 1000
test_interval: 40000
test_nepisode: 10
log_interval: 40000
save_model_interval: 500000
