# Continuous IQL (thesis §7.2.3) as its saved continuous-Pistonball configuration
# (configs/pistonball_continuous/iql_config.json; docs/thesis_configs.md §3.4): FACMAC without a
# mixer; actor lr 5e-4, critic lr 1e-3, buffer 50k, 2,500 start steps, grad-norm clip 50.
extends: facmac
learner: iql_continuous
mixer: ""
mixer_args: null
actor_lr: 0.0005
critic_lr: 0.001
buffer_size: 50000
