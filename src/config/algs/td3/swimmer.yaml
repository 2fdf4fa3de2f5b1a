# TD3 on the single-agent view of ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3): one env, one
# update per step, γ = 0.9999 (the thesis's ~460 run over 1M steps).
gamma: 0.9999
batch_size_run: 1
updates_per_round: 0
t_max: 1000000
