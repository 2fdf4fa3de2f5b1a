# JAD3 on ManyAgent Swimmer 2x2 (SPEC §6, thesis §7.3) as the saved configuration of its
# independent-critics runs, all of which reached 200 (configs/manyagent_swimmer_2x2/jad3/
# independent_critics/jad3_Q_a_no_ids_indep_critifcs_config.json; docs/thesis_configs.md §7, §7.1):
# shared actor, one critic per agent, individual update, actor lr 5e-4, critic lr 1e-3, Adam ε
# 1e-8, gradient clips 0.5, mixer 32 with 2 × 32 hypernetworks, σ 0.5 -> 0.05 from step 0 over
# t_max + 10,000, target σ 0.2 -> 0.05 clipped at 0.5, 10,000 uniform start steps and no update
# before, buffer 500k, τ 0.005, no policy delay. The 8-env rows (tests, seeding, log) are in
# envs/swimmer.yaml.
critic_groups: individual
actor_optimizer_epsilon: null
critic_optimizer_epsilon: null
actor_grad_norm_clip: 0.5
critic_grad_norm_clip: 0.5
mixer_args:
  mixing_embed_dim: 32
sigma_start: 0.5
target_noise_clip: 0.5
start_steps: 10000
learning_starts: 10000
buffer_size: 500000
policy_delay: 1
policy_delay_first: false
exploration_clock: step   # the count at each env step (the 2x2 configurations' counter)
