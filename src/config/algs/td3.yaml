# TD3 on the single-agent view: global state in, the concatenated joint action out; 256 units,
# Q_1-only actor update delayed by 2, target noise N(0, 0.2) clipped at 0.5.
extends: jad3
learner: td3
single_agent_view: true
actor_hidden_dim: 256
critic_hidden_dim: 256
mixer: ""
mixer_args: null
actor_min: false
policy_delay: 2
target_sigma_finish: 0.2
target_noise_clip: 0.5
actor_grad_norm_clip: 0.5
critic_grad_norm_clip: 0.5
