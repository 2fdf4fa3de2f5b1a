# JAD3 on ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3): individual actor update with
# independent (per-agent) critics, the setting with which all of the thesis's runs reached 200.
critic_groups: individual
# τ = 0.001, not the thesis's 0.005: with 0.005 and 1,000 updates per 8,000-step round the mixed
# critic diverges here (critic loss to 1e12 in 100k steps); docs/results.md has the checks.
target_tau: 0.001
# The method's settings as on the other MuJoCo envs here, not its continuous-Pistonball defaults (algs/jad3.yaml).
# The thesis's own swimmer settings: docs/thesis_configs.md §7.
actor_lr: 0.001
actor_optimizer_epsilon: null
buffer_size: 1000000
critic_optimizer_epsilon: null
learning_starts: 0
mixer_args:
  hypernet_embed: 64
  hypernet_layers: 1
policy_delay: 1
policy_delay_first: false
sigma_schedule: zero
start_steps: 0
exploration_clock: step   # the count at each env step (the 2x2 configurations' counter)
