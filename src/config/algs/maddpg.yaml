# MADDPG (thesis §5.2, §7.2.4) as its saved continuous-Pistonball configuration
# (configs/pistonball_continuous/maddpg_config.json; docs/thesis_configs.md §3.5): one central
# critic on state and all actions, 256 units; σ constant 0.1, 2,000 start steps, buffer 50k,
# lr 1e-3 / 1e-3, grad-norm clip 50.
extends: facmac
learner: maddpg
critic: central
critic_hidden_dim: 256   # critic_groups is unused: one central critic
mixer: ""
mixer_args: null
sigma_start: 0.1
sigma_finish: 0.1
critic_lr: 0.001
start_steps: 2000
learning_starts: 2000
buffer_size: 50000
