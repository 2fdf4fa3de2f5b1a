# Defaults for every run. envs/<name>.yaml, then algs/<name>.yaml, then `with` overrides
# replace these. Every key a run may set is declared in one of the three files.

# --- components (names from the registries) ---
runner: episode          # episode: one env, whole episodes
mac: discrete            # controller
batch_size_run: 1        # envs collecting in parallel
single_agent_view: false  # one agent: global state in, the whole action out (TD3/DQN baselines)
plugins: []              # modules to import first, e.g. [my_pkg.my_learner]: they may register components

# --- run length, testing, logging ---
t_max: 100000            # env steps
test_interval: 5000      # env steps between test phases
test_nepisode: 25        # greedy test episodes per test phase
test_seed: 1000000       # test episodes use seeds test_seed .. test_seed + test_nepisode - 1, at every test
log_interval: 5000       # env steps between console lines
use_tensorboard: true    # event file in <run dir>/tb
use_tqdm: true           # progress bar (Sacred's captured output keeps one line of it)
local_results_path: results   # run dirs go to <this>/sacred/<env-config>/<config>/<id>/

# --- checkpoints ---
save_model: true
save_model_interval: 50000    # env steps
checkpoint_path: ""      # a run dir (or its models/ dir, or a checkpoint.pt) to load from
load_step: 0             # 0: latest; else the saved step closest to this
evaluate: false          # with checkpoint_path: only run the test episodes

# --- learning (common) ---
gamma: 0.99
batch_size: 20           # episodes (recurrent) or transitions (feed-forward)
buffer_size: 1000        # episodes or transitions
updates_per_round: 0     # learner updates after each collection round; 0: one per new episode/transition
lr: 0.001
grad_norm_clip: 0.5
torch_threads: 1         # 1 when runs share the cores; 2 makes one continuous run alone ~1.2x faster (docs/performance.md)
