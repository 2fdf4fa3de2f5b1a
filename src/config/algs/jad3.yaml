# JAD3 (thesis §6) with its best continuous-Pistonball settings (§7.2.1): shared actor and critic,
# individual actor update, mixer 64, grad-norm clip 500, target-noise clip 1, σ 0.2 -> 0.05.
learner: jad3
runner: parallel
mac: continuous
actor: mlp_actor
actor_hidden_dim: 64
actor_groups: shared     # shared | individual | [[0], [1, 2, ...]]
critic: agent
critic_hidden_dim: 64
critic_groups: shared
obs_agent_id: false
obs_history: 0           # K previous (observation, action) pairs fed with the observation
mixer: qmix
mixer_args:
  mixing_embed_dim: 64
  hypernet_layers: 1
  hypernet_embed: 64
  monotonic: true
actor_update: individual # individual: min_j Q_a_j (eq. 54); joint: min_j Q_tot_j
actor_min: true          # false: approximation 1 only (TD3 style)
policy_delay: 1          # critic updates per actor + target update
sigma_start: 0.2         # exploration noise, decayed linearly
sigma_finish: 0.05
sigma_anneal_time: 0     # 0: over the whole run (t_max)
target_sigma_start: 0.2  # target policy smoothing noise, decayed over the same steps
target_sigma_finish: 0.05
target_noise_clip: 1.0   # c
start_steps: 0           # uniform random actions for the first steps
actor_lr: 0.001
critic_lr: 0.001
actor_grad_norm_clip: 500.0
actor_preact_reg: 0.0    # λ of a λ·E[z²] penalty on the pre-tanh actor output (0: off, as in the thesis)
critic_grad_norm_clip: 500.0
target_tau: 0.005
batch_size: 100
compile: true            # critic and actor losses as torch.compile graphs (~1.4x faster updates; 5-30 s to compile at the start)
