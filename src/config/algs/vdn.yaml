# VDN with the thesis's settings (§7.1.2): as QMIX, sum mixer, ε over 50k, grad-norm clip 0.5.
extends: qmix
mixer: vdn
mixer_args: null
epsilon_anneal_time: 50000
grad_norm_clip: 0.5
