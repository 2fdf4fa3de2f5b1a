# Transfer on discrete Pistonball (SPEC §6, thesis §7.1.6): QMIX trained on 15 pistons, its agent
# network then evaluated on 100 pistons without training, and fine-tuned there with a new mixer
# (ε 0.05 throughout, grad-norm clip 0.5, lr 5e-4, the source's target agent: its saved
# configuration qmix/qmix_100_fine_tune_config.json, docs/thesis_configs.md §6). "@qmix_15" is
# the run dir of step qmix_15 with the same seed, so each seed's 100-piston runs start from that
# seed's 15-piston run.
#   python -m decomarl experiment experiments/transfer_15_to_100.yaml --backend slurm --partition cpu
description: >-
  QMIX on 15 pistons (100k steps), then on 100 pistons from its agent weights: evaluated without
  training, and fine-tuned for 50k steps. The thesis: return 90 (length 40) without training;
  fine-tuned 92 (length 32), optimal within 30k steps.
seeds: [1, 2, 3, 4, 5]
backend:
  local: {parallel: 2}
  slurm: {time: "12:00:00", cpus_per_task: 1}
  ray: {num_cpus_per_run: 1}
summary: {threshold: 90}
plots:
  - {name: finetune_100, metric: test_return_mean, steps: [finetune_100]}
steps:
  - name: qmix_15
    config: qmix
    env_config: pistonball
    t_max: 100000
  - name: evaluate_100
    config: qmix
    env_config: pistonball
    with:
      env_args.n_pistons: 100
      transfer_from: "@qmix_15"
      evaluate: true
  - name: finetune_100
    config: qmix
    env_config: pistonball
    t_max: 50000
    with:
      env_args.n_pistons: 100
      transfer_from: "@qmix_15"
      epsilon_start: 0.05
      epsilon_finish: 0.05
      grad_norm_clip: 0.5
      lr: 0.0005
      transfer_targets: source   # the saved fine-tune loads the source run's target agent
