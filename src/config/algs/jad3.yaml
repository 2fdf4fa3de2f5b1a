# JAD3 (thesis §6) with its best continuous-Pistonball settings, as its saved configuration
# (configs/pistonball_continuous/jad3/jad3_Q_a_config.json; docs/thesis_configs.md §3.1): FACMAC's
# settings plus TD3's fixes; shared actor and critic, individual actor update, Adam ε 0.01, actor
# lr 5e-4, critic lr 1e-3, actor and targets at critic updates 1, 3, 5, ..., 1,000 uniform start
# steps, buffer 50k, mixer 64 with two hypernetwork layers of 32, grad-norm clip 500, target-noise
# clip 1 (0.5 for the joint update), σ and target σ 0.2 -> 0.05.
extends: facmac
learner: jad3
mixer_args:
  mixing_embed_dim: 64
actor_lr: 0.0005
critic_lr: 0.001
actor_optimizer_epsilon: 0.01
critic_optimizer_epsilon: 0.01
start_steps: 1000
learning_starts: 1000
buffer_size: 50000
actor_update: individual # {individual, joint} | individual: min_j Q_a_j (eq. 54); joint: min_j Q_tot_j
actor_min: true          # bool | min over the two approximations; false: approximation 1 only (TD3 style)
policy_delay: 2          # int [1, inf) | critic updates per actor + target update
policy_delay_first: true     # bool | the actor + target updates come at critic updates 1, d+1, 2d+1, ... (the thesis's code) instead of d, 2d, ...
target_sigma_start: 0.2  # float [0, inf) | target policy smoothing noise, decayed over the σ steps
target_sigma_finish: 0.05    # float [0, inf) | target noise at the end of the decay
target_sigma_clock: env_steps  # {env_steps, critic_updates} | what the target σ's decay counts: env steps (over the σ schedule's steps); critic_updates: updates done, over target_sigma_anneal_time from 0 (the thesis's use_training_steps_to_compute_target_noise)
target_sigma_anneal_time: 0    # int [0, inf) | with target_sigma_clock: critic_updates, the updates of the decay (0: none, σ_target = target_sigma_finish)
target_noise_clip: 1.0   # float [0, inf) | c: the target noise is clipped to [-c, c]
critic_clip_per_approximation: false   # bool | clip each critic+mixer approximation's gradient norm on its own; false: one clip over both (the thesis's code)
actor_grad_norm_clip: 500.0
critic_grad_norm_clip: 500.0
exploration_clock: episode   # σ and start_steps read the count at each episode's start (increase_step_counter: false in the saved configuration)
