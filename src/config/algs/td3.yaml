# TD3 on the single-agent view: global state in, the concatenated joint action out; 256 units,
# Q_1-only actor update delayed by 2, target noise N(0, 0.2) clipped at 0.5.
learner: td3
runner: parallel
mac: continuous
single_agent_view: true
actor: mlp_actor
actor_hidden_dim: 256
actor_groups: shared
critic: agent
critic_hidden_dim: 256
critic_groups: shared
obs_agent_id: false
obs_history: 0
mixer: ""
mixer_args: {}
actor_update: individual
actor_min: false
policy_delay: 2
sigma_start: 0.2
sigma_finish: 0.05
sigma_anneal_time: 0
target_sigma_start: 0.2
target_sigma_finish: 0.2
target_noise_clip: 0.5
start_steps: 0
actor_lr: 0.001
critic_lr: 0.001
actor_grad_norm_clip: 0.5
actor_preact_reg: 0.0    # λ of a λ·E[z²] penalty on the pre-tanh actor output (0: off, as in the thesis)
critic_grad_norm_clip: 0.5
target_tau: 0.005
batch_size: 100
compile: true            # critic and actor losses as torch.compile graphs (~1.4x faster updates; 5-30 s to compile at the start)
