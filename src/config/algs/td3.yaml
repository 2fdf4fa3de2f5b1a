# TD3 on the single-agent view (global state in, the concatenated joint action out) as its saved
# continuous-Pistonball configuration (configs/pistonball_continuous/td3_config.json;
# docs/thesis_configs.md §3.6): 64 units, batch 256, buffer 100k, lr 1e-3 / 1e-3, Adam ε 1e-8,
# Q_1-only actor update at critic updates 1, 3, 5, ..., σ constant 0.2, target noise N(0, 0.5)
# clipped at 0.5, 1,000 start steps, grad-norm clip 0.5.
extends: jad3
learner: td3
single_agent_view: true
batch_size: 256
buffer_size: 100000
actor_lr: 0.001
actor_optimizer_epsilon: null
critic_optimizer_epsilon: null
sigma_finish: 0.2
target_sigma_start: 0.5
target_sigma_finish: 0.5
mixer: ""
mixer_args: null
actor_min: false
target_noise_clip: 0.5
actor_grad_norm_clip: 0.5
critic_grad_norm_clip: 0.5
