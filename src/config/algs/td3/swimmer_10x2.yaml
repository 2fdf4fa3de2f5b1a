# TD3 on the single-agent view of ManyAgent Swimmer 10x2: the 2x2 settings (SPEC §6 gives none
# for 10x2, where the thesis's TD3 learns nothing).
gamma: 0.9999
batch_size_run: 1
updates_per_round: 0
t_max: 1000000
