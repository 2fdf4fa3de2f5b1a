# IQL with the thesis's settings (§7.1.3) as its saved configuration (configs/pistonball_discrete/
# iql_config.json, docs/thesis_configs.md §5.3): QMIX's learner without a mixer, 256 units, ε over
# 70k, grad-norm clip 0.5.
extends: qmix
hidden_dim: 256
mixer: ""
mixer_args: null
epsilon_anneal_time: 70000
grad_norm_clip: 0.5
exploration_clock: step   # ε read at each env step, as the saved configuration (no increase_step_counter)
