# Continuous Pistonball, 15 pistons, each action in [-1, 1] (SPEC §2.1; thesis §7.2); the rest of
# the env is envs/pistonball.yaml.
extends: pistonball
env_args:
  continuous: true
# As every continuous-Pistonball run of the thesis (its saved configurations, docs/thesis_configs.md
# §3): all updates after each finished episode (L + 1 of them after an episode that terminated at
# L, 125 after a full one), tests of 25 episodes every 1,000 steps on the run's own seed, only the
# first test episode seeded.
test_interval: 1000
log_interval: 1000
test_seed: null
test_seeding: first
update_schedule: episode
extra_update_on_termination: true
buffer_size: 100000
