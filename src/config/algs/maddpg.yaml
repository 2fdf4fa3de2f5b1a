# MADDPG (thesis §5.2, §7.2.4): one central critic on state and all actions, 256 units;
# σ 0.1 -> 0.05, grad-norm clip 50.
extends: facmac
learner: maddpg
critic: central
critic_hidden_dim: 256   # critic_groups is unused: one central critic
mixer: ""
mixer_args: null
sigma_start: 0.1
