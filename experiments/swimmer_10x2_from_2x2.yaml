# Transfer on ManyAgent Swimmer (SPEC §6, thesis §7.3, figure 49): JAD3 with one actor and one
# critic for the first agent and one for the rest, trained on 2x2 (the saved configuration
# configs/manyagent_swimmer_2x2/jad3/independent_both/jad3_Q_a_indep_both_config.json: groups
# [[0], [1]], actor lr 1e-3, critic lr 5e-4), then fine-tuned on 10x2 from its actors and critics
# with groups [[0], [1..9]] and a new mixer (configs/manyagent_swimmer_10x2/jad3/
# jad3_Q_a_fine_tune_two_actors_and_criticsconfig.json: σ 0.2 -> 0.05, target σ 0.5 -> 0.05 over
# env steps, actor lr 5e-4, critic lr 1e-3, targets copied from the loaded online networks;
# docs/thesis_configs.md §8.1), beside JAD3 trained on 10x2 from scratch. Per-agent observations
# hold only the agent's own joints (agent_obsk 0), so the networks fit both bodies. "@jad3_2x2" is
# the run dir of step jad3_2x2 with the same seed.
#   python -m decomarl experiment experiments/swimmer_10x2_from_2x2.yaml --backend slurm --partition cpu
description: >-
  JAD3 two actors and two critics (first agent / rest) on ManyAgent Swimmer 2x2, then fine-tuned
  on 10x2 from its weights, against 10x2 from scratch; 4M env steps each, 5 seeds. The thesis: the
  fine-tuned runs reach 500 before 2.5M steps, faster than from scratch (400 by 2M).
seeds: [1, 2, 3, 4, 5]
t_max: 4000000
backend:
  local: {parallel: 2}
  slurm: {time: "48:00:00", cpus_per_task: 1}
  ray: {num_cpus_per_run: 1}
summary: {threshold: [200, 400, 500]}
plots:
  - {name: from_2x2, metric: test_return_mean, steps: [finetune_10x2, scratch_10x2]}
steps:
  - name: jad3_2x2
    config: jad3
    env_config: swimmer
    with:
      actor_groups: [[0], [1]]
      critic_groups: [[0], [1]]
      actor_lr: 0.001
      critic_lr: 0.0005
  - name: finetune_10x2
    config: jad3
    env_config: swimmer_10x2
    with:
      transfer_from: "@jad3_2x2"
      sigma_start: 0.2
      target_sigma_start: 0.5
      target_sigma_clock: env_steps
      actor_lr: 0.0005
  - {name: scratch_10x2, config: jad3, env_config: swimmer_10x2}
