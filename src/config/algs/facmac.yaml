# FACMAC (thesis §5.3) with its best continuous-Pistonball settings, as its saved configuration
# (configs/pistonball_continuous/facmac_config.json; docs/thesis_configs.md §3.3): σ 0.2 -> 0.05
# from step 0 over t_max + start steps, 2,500 uniform start steps before the first update,
# critic lr 5e-4, grad-norm clip 50, mixer 32 with two hypernetwork layers of 32.
# The other continuous methods extend this file.
learner: facmac          # str | learner (registry `learners`)
runner: parallel         # str | runner: parallel collects transitions from batch_size_run envs
mac: continuous          # str | controller: deterministic actors with Gaussian exploration
actor: mlp_actor         # str | actor network (registry `agents`)
actor_hidden_dim: 64     # int [1, inf) | actor hidden units
actor_groups: shared     # groups | which agents share an actor: shared | individual | [[0], [1, 2, ...]]
critic: agent            # str | critic (registry `critics`): agent (per-agent Q_a) or central
critic_hidden_dim: 64    # int [1, inf) | critic hidden units
critic_groups: shared    # groups | which agents share a critic
obs_agent_id: false      # bool | one-hot agent id appended to actor and critic inputs
obs_history: 0           # int [0, inf) | K previous (observation, action) pairs fed with the observation
mixer: qmix              # str | mixer (registry `mixers`); '' for none
mixer_args:              # dict? | passed to the mixer
  mixing_embed_dim: 32   # int [1, inf) | mixing network width
  hypernet_layers: 2     # int [1, 2] | layers of each hypernetwork
  hypernet_embed: 32     # int [1, inf) | hypernetwork hidden units when hypernet_layers is 2
  monotonic: true        # bool | abs() on the mixing weights; false: FACMAC's non-monotonic mixing
sigma_start: 0.2         # float [0, inf) | exploration noise σ, decayed linearly
sigma_finish: 0.05       # float [0, inf) | σ at the end of the decay
sigma_anneal_time: 0     # int [0, inf) | env steps of the σ decay; 0: over the whole run (t_max)
sigma_schedule: zero_plus_start  # {zero, zero_plus_start, after_start} | σ decays from step 0 over sigma_anneal_time; over sigma_anneal_time + start_steps (the thesis's code); or from start_steps on
start_steps: 2500        # int [0, inf) | uniform random actions for the first env steps
learning_starts: 2500
actor_lr: 0.001          # float (0, inf) | actor learning rate
actor_optimizer_epsilon: null    # float? (0, inf) | Adam's ε of the actor optimiser; null: optimizer_epsilon
critic_optimizer_epsilon: null   # float? (0, inf) | Adam's ε of the critic (+ mixer) optimiser; null: optimizer_epsilon
critic_lr: 0.0005        # float (0, inf) | critic (+ mixer) learning rate
actor_grad_norm_clip: 50.0   # float (0, inf) | actor max gradient norm
actor_preact_reg: 0.0    # float [0, inf) | λ of a λ·E[z²] penalty on the pre-tanh actor output (0: off, as in the thesis)
actions_regularization: 0.0  # float [0, inf) | μ of a μ·E[a²] penalty on the actor's actions after tanh (the thesis's code: 1e-3 where on)
critic_grad_norm_clip: 50.0  # float (0, inf) | critic (+ mixer) max gradient norm
target_tau: 0.005        # float (0, 1] | Polyak step of the target networks
batch_size: 100          # int [1, inf) | transitions per update
compile: true            # bool | critic and actor losses as torch.compile graphs (~1.4x faster updates; 5-30 s to compile at the start)
exploration_clock: step   # ε/σ and start_steps read the count at each env step (the saved configuration's counter)
