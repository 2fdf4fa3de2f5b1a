# VDN with the thesis's settings (§7.1.2) as its saved configuration (configs/pistonball_discrete/vdn/
# vdn_shared_config.json, docs/thesis_configs.md §5.2): as QMIX, sum mixer, ε over 30k, grad-norm clip 0.5.
extends: qmix
mixer: vdn
mixer_args: null
grad_norm_clip: 0.5
