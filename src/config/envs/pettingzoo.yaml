# Any PettingZoo ParallelEnv by module path and kwargs (SPEC §2.4): by default SISL Multiwalker
# with its default 3 walkers (continuous, 4 action dims each; needs the sisl extra:
# pip install -e '.[sisl]'). Another env: env_args.env=<module> env_args.kwargs={...}.
# Agents that leave early are masked; shared reward = sum or mean of the agents' rewards.
env: pettingzoo  # str | env adapter (registry `envs`): src/envs/pettingzoo_env.py
env_args:  # dict | passed to the env adapter
  env: pettingzoo.sisl.multiwalker_v10  # str | module whose parallel_env(**kwargs) builds the env
  kwargs: null  # map? | passed to parallel_env (null: its defaults; multiwalker's are n_walkers 3, max_cycles 500, shared_reward, terminate_on_fall and remove_on_fall true)
  reward: mean  # {sum, mean} | shared reward: sum or mean of the per-agent rewards of a step (multiwalker's shared_reward already gives every walker the mean)
  episode_limit: 0  # int [0, inf) | 0: kwargs.max_cycles or the env's max_cycles; N: N steps
  render_mode: ''  # str | '': no rendering; else passed to parallel_env (e.g. rgb_array)
t_max: 2000000
batch_size_run: 8
updates_per_round: 1000
test_interval: 40000
test_nepisode: 10
log_interval: 40000
save_model_interval: 500000
