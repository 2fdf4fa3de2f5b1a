# TransfQMIX (thesis §5.4, §7.1.5): QMIX's learner with a transformer agent and a transformer
# mixer over entities the env declares (EnvInfo.obs_entity_dim / state_entity_dim); the same
# transformer sizes for both (4 heads, 2 blocks, embedding 32, feed-forward ×4), TD(λ = 0.6),
# double-Q, lr 5e-4, grad-norm clip 500, 3,000-episode buffer, ε over 50k steps; as its saved
# configuration (configs/pistonball_discrete/transf_qmix_config.json, docs/thesis_configs.md §5.5):
# no last action in the observation, soft target updates τ 0.005 after every update.
extends: qmix
agent: transformer
mixer: transformer
mixer_args: null
obs_last_action: false
target_unroll_from: 0    # the thesis's TransfQMIX code unrolls its target from step 0
transf_embed: 32         # int [1, inf) | token size of the transformer agent and mixer (a multiple of transf_heads)
transf_heads: 4          # int [1, inf) | attention heads
transf_blocks: 2         # int [1, inf) | transformer blocks
transf_ff_mult: 4        # int [1, inf) | feed-forward width = transf_ff_mult × transf_embed
transf_variant: thesis   # {thesis, standard} | thesis: the TransfQMIX code the thesis ran (heads embed-wide, keys from the first block's input, the mixer's tokens read as its weights); standard: heads of embed/heads features, self-attention per block, linear read-outs
transf_mixer_recurrent: true  # bool | the mixer's weight tokens carry over time steps (thesis); false: learned constant tokens, all steps in one batch
td_lambda: 0.6
lr: 0.0005
grad_norm_clip: 500.0
buffer_size: 3000
epsilon_anneal_time: 50000
exploration_clock: step   # ε read at each env step, as the saved configuration (no increase_step_counter)
