# TD3 on the single-agent view of ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3): one env, one
# update per step, γ = 0.9999 (the thesis's ~460 run over 1M steps).
gamma: 0.9999
batch_size_run: 1
train_seeding: once      # one env, seeded once (only the thesis's 8-env runs reseed every episode)
test_nepisode: 10        # one env: 10 test episodes, only the first seeded (with the run's seed)
test_seeding: first
updates_per_round: 0
t_max: 1000000
# The method's settings as on the other MuJoCo envs here, not its continuous-Pistonball defaults (algs/td3.yaml).
# The thesis's own swimmer settings: docs/thesis_configs.md §7.
actor_hidden_dim: 256
batch_size: 100
buffer_size: 1000000
critic_hidden_dim: 256
learning_starts: 0
policy_delay_first: false
sigma_finish: 0.05
sigma_schedule: zero
start_steps: 0
target_sigma_finish: 0.2
target_sigma_start: 0.2
exploration_clock: step   # the count at each env step (the 2x2 configurations' counter)
