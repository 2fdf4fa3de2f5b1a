# DQN on the joint action, the thesis's single-agent baseline (§7.1.6; SPEC §3, §8): one agent
# sees the global state and picks one of n_actions ** n_agents joint actions (2^15 = 32,768 at
# 15 pistons) with an MLP of 2 × 256 units; double-Q; running reward and return standardisation
# (scales only; the return's scale from the training episodes' returns, see src/learners/dqn.py);
# soft τ 0.005 per update; batch 256 random transitions from a 100k buffer, one update per new
# transition; clip 500; Adam ε 1e-4; ε 1 -> 0.05 over 50k.
# The thesis's runs used 10 pistons and its code's standardisation:
# `with env_args.n_pistons=10 standardisation=thesis`. The scale-only default keeps γ 0.99 and the
# task's optimal policy, and its Q values diverge on Pistonball from 10 pistons (docs/results.md §6).
learner: dqn             # str | learner (registry `learners`)
mac: dqn
runner: parallel
batch_size_run: 1
single_agent_view: true
agent: mlp_q             # str | Q network (registry `agents`)
hidden_dim: 256          # int [1, inf) | units of each of the Q network's two hidden layers
obs_history: 0           # int [0, 0] | previous (observation, action) pairs in the input: DQN sees the state only
epsilon_start: 1.0       # float [0, 1] | ε at step 0
epsilon_finish: 0.05     # float [0, 1] | ε after the decay
epsilon_anneal_time: 50000   # int [0, inf) | env steps of the linear ε decay
double_q: true           # bool | target max at the online network's argmax
standardise_rewards: true    # bool | divide rewards by their running standard deviation (no mean shift)
standardise_returns: true    # bool | learn Q / σ_G, σ_G a running scale of the return (no mean shift; see return_scale_from)
standardisation: scale   # {scale, thesis} | scale: the scales above, no mean shift (keeps the optimal policy); thesis: its code's (r − μ_r)/σ_r, the target net's maxima (x − μ_G)/σ_G and targets (y − μ_G)/σ_G with (μ_G, σ_G) of y (return_scale_from unused)
return_scale_from: episodes  # {episodes, targets} | σ_G: episodes: root mean square of the sampled returns-to-go of training episodes / σ_r; targets: that of the bootstrapped TD targets (EPyMARL's; feeds on itself, diverges at 10 pistons)
target_update_mode: soft # {hard, soft} | hard: copy every target_update_interval updates; soft: polyak target_tau per update
target_update_interval: 200  # int [1, inf) | updates between hard target copies
target_tau: 0.005        # float (0, 1] | Polyak step per update (soft mode)
optimizer_epsilon: 0.0001    # float (0, inf) | Adam's ε
batch_size: 256
buffer_size: 100000
grad_norm_clip: 500.0
extra_update_on_termination: true   # L + 1 updates for an episode that terminated at L (the saved configuration's n_batches_to_sample: -1)
updates_per_round: 0      # one update per new transition on every env config (not the 1,000 per round of the generic adapters' 8-env schedule)
exploration_clock: step   # ε/σ and start_steps read the count at each env step (the saved configuration's counter)
