# Continuous IQL (thesis §7.2.3): FACMAC without a mixer; grad-norm clip 50.
extends: facmac
learner: iql_continuous
mixer: ""
mixer_args: null
