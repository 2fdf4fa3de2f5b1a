# QMIX with the thesis's best Pistonball settings (§7.1.1): shared net, last action in, no id,
# ε 1 -> 0.05 over 30k steps, grad-norm clip 50, lr 0.001, 1000-episode buffer, batch 20.
learner: q_learner
mac: discrete
agent: rnn
hidden_dim: 64
agent_groups: shared    # shared | individual | [[0, 14], [1, 2, ..., 13]]
obs_last_action: true
obs_agent_id: false
mixer: qmix
mixer_args:
  mixing_embed_dim: 32
  hypernet_layers: 1     # QMIX's single-linear-layer hypernetworks
  hypernet_embed: 64     # hidden units when hypernet_layers is 2
  monotonic: true
epsilon_start: 1.0
epsilon_finish: 0.05
epsilon_anneal_time: 30000
double_q: true
standardise_rewards: false
target_update_mode: hard # hard: copy every target_update_interval updates; soft: polyak target_tau per update
target_update_interval: 200
target_tau: 0.005
grad_norm_clip: 50.0
