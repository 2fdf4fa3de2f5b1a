# QMIX with the thesis's best Pistonball settings (§7.1.1), as its saved configuration
# (configs/pistonball_discrete/qmix/qmix_shared_config.json, docs/thesis_configs.md §5.1): shared
# net, last action in, no id, ε 1 -> 0.05 over 30k steps, grad-norm clip 50, lr 0.001,
# 1000-episode buffer, batch 20, hypernetworks of two layers with 32 units, soft target updates
# (τ 0.005 after every update), the target GRU unrolled from step 1 as the thesis's code. VDN,
# IQL and TransfQMIX extend this file.
learner: q_learner       # str | learner (registry `learners`)
agent: rnn               # str | agent network (registry `agents`)
hidden_dim: 64           # int [1, inf) | GRU units
agent_groups: shared     # groups | which agents share a network: shared | individual | [[0, 14], [1, 2, ..., 13]]
obs_last_action: true    # bool | one-hot last action appended to the observation
obs_agent_id: false      # bool | one-hot agent id appended to the observation
mixer: qmix              # str | mixer (registry `mixers`); '' for none (IQL)
mixer_args:              # dict? | passed to the mixer
  mixing_embed_dim: 32   # int [1, inf) | mixing network width
  hypernet_layers: 2     # int [1, 2] | 1: single linear layers (the QMIX paper); 2: two with a ReLU between
  hypernet_embed: 32     # int [1, inf) | hypernetwork hidden units when hypernet_layers is 2
  monotonic: true        # bool | abs() on the mixing weights
epsilon_start: 1.0       # float [0, 1] | ε at step 0
epsilon_finish: 0.05     # float [0, 1] | ε after the decay
epsilon_anneal_time: 30000   # int [0, inf) | env steps of the linear ε decay
double_q: true           # bool | target max at the online network's argmax
target_unroll_from: 1    # int [0, 1] | step at which the target network's recurrence starts from a zero hidden state: 1 as the thesis's QMIX code (the target Q at step t + 1 never saw step 0); 0 from step 0, as the online network (EPyMARL)
td_lambda: 0.0           # float [0, 1] | TD(λ) targets over whole episodes; 0: one-step targets
standardise_rewards: false   # bool | divide rewards by their running standard deviation
standardise_rewards_shift: false  # bool | with standardise_rewards: also subtract the running mean (can change the optimal policy of an env that ends early with a time penalty)
target_update_mode: soft # {hard, soft} | hard: copy every target_update_interval updates; soft: polyak target_tau per update
target_update_interval: 200  # int [1, inf) | updates between hard target copies
target_tau: 0.005        # float (0, 1] | Polyak step per update (soft mode)
grad_norm_clip: 50.0
# One env and one update per new episode on every env config (the generic adapters' env configs
# ask for 8 envs and 1,000 updates per round, the schedule of the transition methods).
batch_size_run: 1
updates_per_round: 0
