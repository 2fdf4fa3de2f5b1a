# JAD3 (thesis §6) with its best continuous-Pistonball settings (§7.2.1): FACMAC's settings plus
# TD3's fixes; shared actor and critic, individual actor update, mixer 64, grad-norm clip 500,
# target-noise clip 1, σ 0.2 -> 0.05.
extends: facmac
learner: jad3
mixer_args:
  mixing_embed_dim: 64
actor_update: individual # {individual, joint} | individual: min_j Q_a_j (eq. 54); joint: min_j Q_tot_j
actor_min: true          # bool | min over the two approximations; false: approximation 1 only (TD3 style)
policy_delay: 1          # int [1, inf) | critic updates per actor + target update
policy_delay_first: false    # bool | the actor + target updates come at critic updates 1, d+1, 2d+1, ... (the thesis's code) instead of d, 2d, ...
target_sigma_start: 0.2  # float [0, inf) | target policy smoothing noise, decayed over the σ steps
target_sigma_finish: 0.05    # float [0, inf) | target noise at the end of the decay
target_noise_clip: 1.0   # float [0, inf) | c: the target noise is clipped to [-c, c]
critic_clip_per_approximation: false   # bool | clip each critic+mixer approximation's gradient norm on its own; false: one clip over both (the thesis's code)
actor_grad_norm_clip: 500.0
critic_grad_norm_clip: 500.0
