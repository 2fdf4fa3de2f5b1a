# JAD3 on the Ant direction experiment as the thesis ran it (configs/ant/jad3_config.json of its
# repository): batch 256, 10k uniform start steps before the first update, σ 0.2 -> 0.1, target σ
# 0.5 -> 0.2 clipped at 0.5, actor and targets every 2 critic updates, grad-norm clip 0.5, mixer 32
# with two hypernetwork layers of 32.
batch_size: 256
start_steps: 10000
learning_starts: 10000
sigma_finish: 0.1
target_sigma_start: 0.5
target_sigma_finish: 0.2
target_noise_clip: 0.5
actor_grad_norm_clip: 0.5
critic_grad_norm_clip: 0.5
mixer_args:
  mixing_embed_dim: 32
# lr 1e-3 / 1e-3, Adam ε 1e-8, buffer 1M, σ decays from step 0 over t_max + start steps, 20 test
# episodes (docs/thesis_configs.md §9)
actor_lr: 0.001
actor_optimizer_epsilon: null
critic_optimizer_epsilon: null
buffer_size: 1000000
test_nepisode: 20
