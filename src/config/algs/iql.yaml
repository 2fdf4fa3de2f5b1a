# IQL with the thesis's settings (§7.1.3): QMIX's learner without a mixer, 256 units, ε over 70k.
extends: qmix
hidden_dim: 256
mixer: ""
mixer_args: null
epsilon_anneal_time: 70000
