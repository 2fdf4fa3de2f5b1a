# Defaults for every run. envs/<name>.yaml, then algs/<name>.yaml, then `with` overrides
# replace these. Every key a run may set is declared in one of the three files, with its type
# and range after the '#' (`<type>[?] [range] | description`, see src/config_schema.py).

# --- components (names from the registries) ---
runner: episode          # str | runner: episode (one env, whole episodes) or parallel (transitions, batch_size_run envs)
mac: discrete            # str | controller
batch_size_run: 1        # int [1, 256] | envs collecting in parallel (each in its own process when > 1 and env_processes)
env_processes: true      # bool | with batch_size_run > 1: each env in its own worker process (answers bounded by env_step_timeout); false: all stepped in this process one after another, the same episodes without IPC (cheaper when a run has one core: docs/performance.md)
single_agent_view: false  # bool | one agent: global state in, the whole action out (TD3/DQN baselines)
plugins: []              # strs | modules to import first, e.g. [my_pkg.my_learner]: they may register components

# --- run length, testing, logging ---
t_max: 100000            # int [1, inf) | env steps
test_interval: 5000      # int [1, inf) | env steps between test phases
test_nepisode: 25        # int [1, 1000] | greedy test episodes per test phase
train_seeding: once      # {once, each_episode} | once: training env i's first episode is seeded with seed + i, then its generator runs on; each_episode: every training episode of env i starts from seed + i (the thesis's 8-env runs: 8 fixed starts)
test_env_args: null      # map? | overrides of env_args for the test envs only, e.g. {rotate: false} (the Ant evaluated without its rotation); null: the same env_args
test_seed: 1000000       # int? [0, 4294967295] | test episodes use seeds test_seed .. test_seed + test_nepisode - 1, at every test; null: start from the run's seed (the thesis's code)
test_seeding: each       # {each, first} | each: seed test_seed + i for test episode i; first: only the first is seeded, the rest continue its env's generator (the thesis's code)
log_interval: 5000       # int [1, inf) | env steps between console lines (metrics.json is flushed then too)
use_tensorboard: true    # bool | event file in <run dir>/tb
use_tqdm: true           # bool | progress bar (Sacred's captured output keeps one line of it)
local_results_path: results   # str | run dirs go to <this>/sacred/<env-config>/<config>/<id>/
observers: [file]        # strs | run records: file (run dirs under local_results_path), sql (needs sql_url), mongo (needs mongo_url), wandb (wandb_* keys)
sql_url: ""              # str | SQLAlchemy URL for the sql observer: sqlite:///runs.db or postgresql://user@host:port/db
mongo_url: ""            # str | MongoDB URL for the mongo observer: mongodb://host:port/db
wandb_project: decomarl  # str | W&B project of the wandb observer
wandb_entity: ""         # str | W&B entity (user or team); '': the account's default
wandb_group: ""          # str | W&B run group (e.g. one per study); '': none
wandb_mode: offline      # {offline, online, disabled} | offline: written to <run dir>/wandb/, uploaded later with `wandb sync`
env_step_timeout: 600.0  # float (0, inf) | seconds an env worker may take to answer one call before the run stops naming it

# --- checkpoints ---
save_model: true         # bool | write checkpoints
save_model_interval: 50000    # int [1, inf) | env steps between checkpoints
save_buffer: true        # bool | checkpoints hold the replay buffer (needed for a bit-exact resume; large on MuJoCo)
checkpoint_path: ""      # str | a run dir (or its models/ dir, or a checkpoint.pt) to load from
load_step: 0             # int [0, inf) | 0: latest; else the saved step closest to this
evaluate: false          # bool | with checkpoint_path or transfer_from: only run the test episodes
resume: ""               # str | a run dir to continue in place: its latest checkpoint, the same run record (metrics and cout.txt go on)
seeds: null              # list? | several seeds, e.g. [1,2,3,4,5]: one ordinary run (and run dir) per seed, each exactly the run `seed=<s>`, seeds_parallel at a time; null: the one run of `seed`
seeds_parallel: 1        # int [1, 64] | with seeds (or a resume list): how many of its runs train at once, each in its own process
transfer_from: ""        # str | a run dir (or its models/ dir, or a checkpoint.pt; load_step picks the step) whose agent weights (agent network; actors and per-agent critics) start this run with a fresh mixer and optimisers at t_env 0; the agent count may differ
transfer_targets: online # {online, source} | with transfer_from, target networks start as copies of the loaded online ones (the thesis) or load the source's targets

# --- learning (common) ---
gamma: 0.99              # float [0, 1] | discount factor
batch_size: 20           # int [1, inf) | episodes (recurrent) or transitions (feed-forward) per update
buffer_size: 1000        # int [1, inf) | replay capacity in the method's buffer unit: episodes for episode buffers (qmix, vdn, iql, transf_qmix, maddpg_discrete), transitions for transition buffers (dqn, the continuous methods); at least batch_size; set by a method's YAML or by an env config whose methods all use one unit
learning_starts: 0       # int [0, inf) | no learner updates before this many env steps (beside start_steps' random actions)
updates_per_round: 0     # int [0, inf) | learner updates after each collection round; 0: one per new episode/transition
extra_update_on_termination: false  # bool | with updates_per_round 0: one more update for each episode of the round that terminated before its time limit (the thesis's code counts the terminal slot: L + 1 updates after an episode that ends at L)
update_schedule: round   # {round, episode} | round: a round's updates right after it; episode: saved up until an episode ends (the thesis's code)
exploration_clock: episode  # {episode, step} | the env-step count the ε/σ schedules and start_steps read while an episode (a parallel round) is collected: episode: the count when it began (the thesis's increase_step_counter: false); step: the count at each step
lr: 0.001                # float (0, inf) | learning rate
optimizer_epsilon: 1.0e-8 # float (0, inf) | Adam's ε (PyTorch's default); continuous methods: actor_/critic_optimizer_epsilon override it
grad_norm_clip: 0.5      # float (0, inf) | max gradient norm
keep_freed_memory: true  # bool | keep freed memory mapped (glibc mallopt): ~75x fewer page faults, ~1.2x faster QMIX update (bench/allocator.py)
device: cpu              # str | cpu, cuda, cuda:<index> or auto (a GPU if torch sees one): where learners, replay buffers and the acting forward run; envs and random generators stay on the CPU (docs/usage.md: On a GPU)
torch_threads: 1         # int [1, 256] | 1 when runs share the cores; 2 makes one continuous run alone ~1.2x faster (docs/performance.md)
