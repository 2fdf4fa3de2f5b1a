# Discrete MADDPG (thesis §5.2, §7.1.4) with its saved Pistonball settings (SPEC §8): GRU actors
# (64, last action in, no id) giving logits, a hard Gumbel-softmax (temperature 1) into one central
# critic (256) on the state and all one-hot actions, TD(λ = 0.8) targets with the target actors'
# greedy actions, ε-greedy 1 -> 0.05 over 70k, lr 0.001, Adam ε 1e-4, clip 0.5, soft τ 0.005.
# `with exploration=gumbel` explores by Gumbel noise instead; `test_epsilon=0.05` the thesis's
# last test (§7.1.4: 93 against < 90 with greedy tests).
learner: maddpg_discrete # str | learner (registry `learners`)
mac: gumbel              # str | controller: recurrent actors giving logits, Gumbel or ε-greedy exploration
agent: rnn               # str | actor network (registry `agents`)
hidden_dim: 64           # int [1, inf) | GRU units
agent_groups: shared     # groups | which agents share an actor: shared | individual | [[0, 14], [1, 2, ..., 13]]
obs_last_action: true    # bool | one-hot last action appended to the observation
obs_agent_id: false      # bool | one-hot agent id appended to the observation
exploration: epsilon     # {gumbel, epsilon} | gumbel: sample softmax(logits) (Gumbel-max); epsilon: ε-greedy on the logits
epsilon_start: 1.0       # float [0, 1] | ε at step 0 (exploration: epsilon)
epsilon_finish: 0.05     # float [0, 1] | ε after the decay
epsilon_anneal_time: 70000   # int [0, inf) | env steps of the linear ε decay
test_epsilon: 0.0        # float [0, 1] | ε of the test episodes (0: greedy), either exploration mode
gumbel_temperature: 1.0  # float (0, inf) | τ of the straight-through Gumbel-softmax in the actor loss
actor_logit_reg: 0.0     # float [0, inf) | λ of a λ·E[logits²] penalty in the actor loss (MADDPG reference code: 0.001; 0: off, as in the thesis)
critic: central          # str | critic (registry `critics`): central Q(s, u_1..u_N)
critic_hidden_dim: 256   # int [1, inf) | critic hidden units
critic_lr: 0.001         # float (0, inf) | critic learning rate (lr: the actors')
td_lambda: 0.8           # float [0, 1] | λ of the TD(λ) critic targets (0: one-step)
optimizer_epsilon: 0.0001    # Adam ε of the actor and critic optimisers
target_update_mode: soft # {hard, soft} | hard: copy every target_update_interval updates; soft: polyak target_tau per update
target_update_interval: 200  # int [1, inf) | updates between hard target copies
target_tau: 0.005        # float (0, 1] | Polyak step per update (soft mode)
buffer_size: 1000
exploration_clock: step   # ε read at each env step, as the saved configuration (no increase_step_counter)
# One env and one update per new episode on every env config (the generic adapters' env configs
# ask for 8 envs and 1,000 updates per round, the schedule of the transition methods).
batch_size_run: 1
updates_per_round: 0
