# The run schedule of the MuJoCo-sized envs: 8 envs collecting in parallel, 1,000 updates per
# round of 8,000 steps, 10 test episodes every 40,000 steps. Extended by
# envs/gym_split.yaml, envs/pettingzoo.yaml and (through profiles/mamujoco.yaml) the MaMuJoCo envs.
batch_size_run: 8
env_processes: false  # the 8 envs stepped in the run's own process: whole JAD3 Swimmer 10x2 runs 2.0x faster on one core, 1.17x on two (bench/env_processes.py)
updates_per_round: 1000
test_interval: 40000
test_nepisode: 10
log_interval: 40000
save_model_interval: 500000
