# MADDPG (thesis §5.2, §7.2.4): one central critic on state and all actions, 256 units;
# σ 0.1 -> 0.05, grad-norm clip 50.
learner: maddpg
runner: parallel
mac: continuous
actor: mlp_actor
actor_hidden_dim: 64
actor_groups: shared
critic: central
critic_hidden_dim: 256
critic_groups: shared    # unused: one central critic
obs_agent_id: false
obs_history: 0
mixer: ""
mixer_args: {}
sigma_start: 0.1
sigma_finish: 0.05
sigma_anneal_time: 0
start_steps: 0
actor_lr: 0.001
critic_lr: 0.001
actor_grad_norm_clip: 50.0
actor_preact_reg: 0.0    # λ of a λ·E[z²] penalty on the pre-tanh actor output (0: off, as in the thesis)
critic_grad_norm_clip: 50.0
target_tau: 0.005
batch_size: 100
compile: true            # critic and actor losses as torch.compile graphs (~1.4x faster updates; 5-30 s to compile at the start)
