"""JAD3 and FACMAC, DecoMARL against the thesis author's own code: continuous 15-piston Pistonball
and ManyAgent Swimmer 2x2 / 10x2.

    .venv/bin/python bench/vs_thesis.py env       [--peer-src DIR] [--setup pistonball|swimmer_2x2|swimmer_10x2] [--episodes 8]
    .venv/bin/python bench/vs_thesis.py update    [--peer-src DIR] [--setup NAME ...] [--updates K] [--perturb-noise 1.0] [--dtype float64]
    .venv/bin/python bench/vs_thesis.py train     [--peer-src DIR] --seeds 0 1 2 --t-max 30000 --out DIR
    .venv/bin/python bench/vs_thesis.py summarise DIR...

The thesis's code is QuimMarset/TFM at a pinned commit (PEER_URL, PEER_COMMIT), taken from
``--peer-src`` (a checkout, an extracted ``git archive PEER_COMMIT src configs``, or a git directory,
which is then archived) or else cloned into ``--workdir``. Its ``src/`` is copied (into
``--workdir``/peer/src, or for ``train`` into ``--out``/peer_src) and the copy gets the minimal textual
patches in PATCHES, each printed when applied, all for newer libraries (PettingZoo 1.28, numpy 2, no
old ``gym``): no learner, controller, module, buffer or runner code is touched, and the env only gets a
renamed import, the new reset return and one type conversion of a piston's new height. The MuJoCo
setups add MUJOCO_PATCHES: Gymnasium 1.x for gym 0.26 in the imports of its MaMuJoCo copy, the
wrapped env's ``data`` read from ``unwrapped_env``, and its Swimmer XML's ``option collision="predefined"``
(which MuJoCo 3+ rejects; with no contact pairs it meant no contacts) as ``flag contact="disable"``.
Pistonball's run configuration is its saved ``configs/pistonball_continuous/jad3/jad3_Q_a_config.json``
(PEER_CONFIG); ours is ``--config=jad3 --env-config=pistonball_continuous``. The setups of ``update``
(SETUPS; ``env --setup`` takes their envs):

  pistonball            jad3_Q_a_config.json                       against jad3 x pistonball_continuous
  swimmer_2x2_jad3      manyagent_swimmer_2x2/jad3/independent_critics/jad3_Q_a_no_ids_indep_critifcs_config.json
                                                                   against jad3 x swimmer
  swimmer_2x2_facmac    manyagent_swimmer_2x2/facmac_config.json   against facmac x swimmer with target_tau=0.005
  swimmer_10x2_jad3     manyagent_swimmer_10x2/jad3/two_actors_and_critics/jad3_Q_a_two_actors_and_critics_config.json
                                                                   against jad3 x swimmer_10x2
  swimmer_10x2_facmac   manyagent_swimmer_10x2/facmac_config.json  against facmac x swimmer_10x2 with target_tau=0.005

Keys a saved Swimmer file lacks (the 2x2 files, written by an earlier code) come from the code's
own config/default.yaml and config/algs/<name>.yaml, as its main.py merges them; FACMAC 10x2's
``scenario: Manyagent_Swimmer``, a name its code rejects, is read as ``manyagent_swimmer``. Both are
printed. FACMAC's ``target_tau`` is the saved 0.005 for the check (our recipe's 0.001 is a control).

env        The thesis's env as its runner builds it (``envs.REGISTRY[env](**env_args)``) and ours from our
           config's env_args, reset with the same seed and stepped with the same actions. Pistonball: its
           wrapper, PettingZoo 1.28's parallel conversion, its copy of pistonball, against our
           ``PistonballEnv``; uniform
           random actions, and a scripted slope (pistons right of the ball up, the others down, read from
           our state) that rolls the ball to the wall (7 of seeds 0-7; random ones never get there).
           Swimmer: its MujocoMulti (its own ManyAgentSwimmerEnv and XML) against our ``mamujoco``
           (Gymnasium-Robotics' MaMuJoCo, Gymnasium's Swimmer-v5), uniform random actions, whole
           1,000-step episodes; its float64 observations and state compared as its buffer stores them
           (float32). Every step compares observations, state, reward,
           ``terminated`` and "episode over" (``terminated or truncated``: the thesis's wrapper also
           reports a time cut on a terminal last step, ours does not; its runner reads ``terminated``).
update     The thesis's learner (``JAD3Learner``, ``FACMACLearner``) built by its own ``Runner`` from the
           saved JSON (CPU), ours from our config; our initial weights, targets included (perturbed, so
           targets differ from the online networks), are copied into theirs (our groups map to its
           ``shared_but_first_*`` nets: agent 0, the others); both get the same K batches of random
           transitions (Pistonball: 0/1 flags; Swimmer: Gaussian observations and states, never
           terminated) at the t_env its trainer passes (Pistonball 125 further per update; Swimmer's
           8 envs: 1,000 updates per round, all at the round's t_env, the first round at 16,000) and the
           same N(0, 1) draws for the target noise, which each side scales by its own σ_target
           schedule and clips. After each update: the largest relative difference over every
           parameter (actors, critics, mixers, all targets; rows: the first 12, every 100th, the
           first of each round, the last). Beside it (``--rounding-reference``, on by default) the same
           updates of our learner against a copy of itself whose weights start one unit in the last
           place apart (x (1 + 2^-52)): how far rounding differences grow by themselves on these
           batches. A setup passes when every update is within ``--tol`` as long as the reference
           stays within tol / REF_FACTOR (past that, rounding alone has grown too far to tell a
           difference in the maths from it). Negative controls then repeat ``--control-updates`` of it
           with our target noise scaled by ``--control-noise`` (JAD3) and with the setup's own
           controls (FACMAC: our recipe's τ 0.001; 10x2: no action penalty on our side), to show the
           check can fail. A table of the settings both read comes first, a summary last. Both sides run in float64
           (``--dtype``; the terminal flags stay float32 on both, as the thesis's learner casts them,
           which makes γ·(1 − d) float32 there): in float32, rounding alone can flip the sign of an
           entry of a mixer's W1 = |hyper_w1(s)| lying within ~1e-7 of 0, and with it the sign of its
           gradient, after which the two runs part at ~1e-4 (``--dtype float32``, seed 0: update 8).
           Our losses run eagerly (``compile: false``; compiled against eager is
           tests/test_compiled_losses.py).
train      The thesis's own training, ``main.run_repetition`` with the saved JSON (only ``t_max`` and
           ``use_cuda: false`` changed), one seed per subprocess: seed s is its repetition s (seed 0 + s
           for numpy, random, torch and the env). niced, one torch thread. Its Logger needs
           tensorboard-logger 0.1.0, whose generated protobuf files need protobuf < 4: both are installed
           with pip into ``--workdir``/pydeps (``--target``, no deps), on PYTHONPATH for these runs only.
           main.py star-imports ``utils.plot_results`` (matplotlib, seaborn) for the plots after all
           repetitions; the launcher puts an empty module in its place. cwd is the run's directory
           (``utils/constant_paths.py`` makes ./results at import). Then as ``summarise``.
summarise  Per run directory (the thesis's files: metrics.json, config.json, console_otput.txt): the
           greedy test return of every test phase (mean of 25 episodes; the first phase comes after the
           first training episode, t_env 125), final, best, first t_env with a test return >= 90, and the
           wall-clock from the date lines the thesis writes at its start and end; partial runs (still
           going, or stopped) are marked. Then how many runs reached 90 by t_env 25k.

What still differs between the two codes (outside what ``env`` and ``update`` compare, or too rare
for them to meet):
random streams (the thesis: global numpy/torch generators, seed 0 + s; ours: separate generators,
so seed s there and here are unrelated runs); replay batches (thesis: without repeats, ours: with);
the thesis's uniform start actions last while t_env <= 1000 (9 episodes), ours while < 1000 (8); its
termination test uses the unclipped float ball position, ours PettingZoo 1.28's clipped int (at most
one step earlier); 125 updates after an episode that terminates exactly at step 125, ours 126; its
first test phase is after the first episode, ours at t = 0; libraries (the thesis: PettingZoo 1.22.3,
pymunk 6.4, numpy 1.23, torch 1.12 on CUDA; here both codes run PettingZoo 1.28, pymunk 7, numpy 2,
torch 2.13 on CPU) and our fused Adam on one flat tensor (float rounding only).
"""
from __future__ import annotations

import argparse
import copy
import glob
import io
import json
import logging
import os
import shlex
import shutil
import subprocess
import sys
import tarfile
import time
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any, NoReturn

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEER_URL = "https://github.com/QuimMarset/TFM"
PEER_COMMIT = "2094482fbd47e6dfe8133fe270c8792ce26ce123"
PEER_CONFIG = "configs/pistonball_continuous/jad3/jad3_Q_a_config.json"
OUR_CONFIG = ("jad3", "pistonball_continuous")
PYDEPS = ["tensorboard-logger==0.1.0", "protobuf==3.20.3"]
THRESHOLD, BY_T = 90.0, 25000
RUN_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "PYGAME_HIDE_SUPPORT_PROMPT": "1"}


def optional_import(line: str, reason: str) -> str:
    """``from a import B`` -> the same inside ``try``, ``B = None`` when it cannot be imported."""
    name = line.split(" import ")[1].strip()
    return f"try:  # [vs_thesis] {reason}\n    {line}\nexcept ImportError:\n    {name} = None\n"


MUJOCO_REASON = "needs the old `gym` package; not used for Pistonball"
# (file under src/, old text (must occur once), new text, reason)
PATCHES: list[tuple[str, str, str, str]] = [
    ("envs/petting_zoo/pistonball/pistonball_env.py",
     "from pettingzoo.utils import agent_selector,",
     "from pettingzoo.utils import AgentSelector as agent_selector,",
     "PettingZoo 1.28 calls the class AgentSelector (agent_selector is its module now); the thesis pinned 1.22.3"),
    ("envs/petting_zoo/pistonball/pistonball_wrapper.py",
     "obs_dict = self.env.reset(seed)",
     "obs_dict, _ = self.env.reset(seed)",
     "PettingZoo 1.28's parallel reset returns (observations, infos); 1.22.3 returned the observations"),
    *[("envs/__init__.py", line + "\n", optional_import(line, MUJOCO_REASON),
       f"{line.split(' import ')[1]}: {MUJOCO_REASON}")
      for line in ("from envs.multiagent_mujoco.mujoco_multi import MujocoMulti",
                   "from envs.multiagent_mujoco.ant_multi_direction import AntMultiDirectionMultiAgentEnv")],
    ("envs/petting_zoo/pistonball/pistonball_env.py",
     "cap(piston.position[1] - v * self.pixels_per_position),",
     "np.asarray(cap(piston.position[1] - v * self.pixels_per_position)).item(),",
     ("numpy 2 refuses float() of the shape-(1,) array a (1,) action gives here (numpy 1.23 converted it); "
      ".item() hands pymunk the same value")),
]

GYMNASIUM_REASON = ("gym 0.26 (the thesis's) is not installed; Gymnasium 1.x has the same MujocoEnv, utils, "
                    "Box and TimeLimit")
# for the MuJoCo setups of `env` and `update` (its Runner builds the env for the shapes): newer libraries
MUJOCO_PATCHES: list[tuple[str, str, str, str]] = [
    ("envs/multiagent_mujoco/mujoco_multi.py",
     "import gym\nfrom gym.spaces import Box\nfrom gym.wrappers import TimeLimit\n",
     "import gymnasium as gym\nfrom gymnasium.spaces import Box\nfrom gymnasium.wrappers import TimeLimit\n",
     GYMNASIUM_REASON),
    *[(f"envs/multiagent_mujoco/{name}.py", old, old.replace("from gym", "from gymnasium"), GYMNASIUM_REASON)
      for name in ("manyagent_swimmer", "manyagent_ant")  # mujoco_multi imports both
      for old in ("from gym import utils\nfrom gym.envs.mujoco import mujoco_env\n", "from gym.spaces import Box\n")],
    ("envs/multiagent_mujoco/mujoco_multi.py",
     "build_obs(self.env.data,",
     "build_obs(self.unwrapped_env.data,",
     "Gymnasium 1.x wrappers no longer pass attribute reads on to the env (gym 0.26's did); "
     "unwrapped_env is the same MujocoEnv"),
    ("envs/multiagent_mujoco/assets/manyagent_swimmer.xml.template",
     '<option collision="predefined" density="4000" integrator="RK4" timestep="0.01" viscosity="0.1"/>',
     '<option density="4000" integrator="RK4" timestep="0.01" viscosity="0.1"><flag contact="disable"/></option>',
     "MuJoCo 3+ rejects option/@collision; 'predefined' with no <contact><pair> meant no contacts at all, "
     "which flag contact='disable' keeps"),
]


@dataclass(frozen=True)
class Setup:
    """One saved configuration of the thesis against ours, for ``update``."""
    peer_config: str  # the saved JSON, under the thesis's repository
    ours: tuple[str, str]  # our --config, --env-config
    mujoco: bool  # MaMuJoCo: MUJOCO_PATCHES, Gaussian obs/state, never terminated (a time limit only)
    t_env: int  # t_env of the first update ...
    t_env_step: int  # ... and how far it moves ...
    updates_per_step: int  # ... after this many updates
    updates: int  # default number of updates compared
    # our keys set to the saved file's values for the check: deviations of our recipe
    overrides: dict[str, Any] = field(default_factory=dict)
    # env_args of the saved file that its own code cannot read as written (-> what the check uses, why)
    peer_env_fixes: dict[str, tuple[Any, str]] = field(default_factory=dict)
    # negative controls besides the target-noise one: (what, our config overrides)
    controls: tuple[tuple[str, dict[str, Any]], ...] = ()


# Swimmer: 8 envs, 1,000 updates after each round of 8 x 1,000 steps, all at the round's t_env; the
# first round with updates ends at t_env 16,000 (start_steps 10,000). 1,010 updates cross into round 2.
SWIMMER_ROUNDS = dict(mujoco=True, t_env=16000, t_env_step=8000, updates_per_step=1000, updates=1010)
FACMAC_SAVED_TAU = {"target_tau": 0.005}  # our FACMAC Swimmer recipes run 0.001 (docs/results.md §3.2)
FACMAC_TAU_CONTROL = ("our recipe's target_tau 0.001 (the saved file: 0.005)", {"target_tau": 0.001})
SETUPS: dict[str, Setup] = {
    # Pistonball: the tests of §2.4; t_env 125 further per update
    "pistonball": Setup(PEER_CONFIG, OUR_CONFIG, mujoco=False, t_env=5000, t_env_step=125, updates_per_step=1,
                        updates=12),
    "swimmer_2x2_jad3": Setup(
        "configs/manyagent_swimmer_2x2/jad3/independent_critics/jad3_Q_a_no_ids_indep_critifcs_config.json",
        ("jad3", "swimmer"), **SWIMMER_ROUNDS),
    "swimmer_2x2_facmac": Setup(
        "configs/manyagent_swimmer_2x2/facmac_config.json", ("facmac", "swimmer"), **SWIMMER_ROUNDS,
        overrides=FACMAC_SAVED_TAU, controls=(FACMAC_TAU_CONTROL,)),
    "swimmer_10x2_jad3": Setup(
        "configs/manyagent_swimmer_10x2/jad3/two_actors_and_critics/jad3_Q_a_two_actors_and_critics_config.json",
        ("jad3", "swimmer_10x2"), **SWIMMER_ROUNDS),
    "swimmer_10x2_facmac": Setup(
        "configs/manyagent_swimmer_10x2/facmac_config.json", ("facmac", "swimmer_10x2"), **SWIMMER_ROUNDS,
        overrides=FACMAC_SAVED_TAU,
        peer_env_fixes={"scenario": ("manyagent_swimmer", "its code knows 'manyagent_swimmer' only "
                                     "(get_parts_and_edges raises 'UNKNOWN label environment: Manyagent_Swimmer')")},
        controls=(FACMAC_TAU_CONTROL, ("no action penalty on our side (actions_regularization 0)",
                                   {"actions_regularization": 0.0}))),
}

# (what, our key (dotted), the thesis's key), printed by `update`
SETTINGS: list[tuple[str, str, str]] = [
    ("discount", "gamma", "gamma"),
    ("batch", "batch_size", "batch_size"),
    ("buffer (transitions)", "buffer_size", "buffer_size"),
    ("actor lr", "actor_lr", "lr"),
    ("critic + mixer lr", "critic_lr", "critic_lr"),
    ("Adam eps, actor", "actor_optimizer_epsilon", "optimizer_epsilon"),
    ("Adam eps, critic", "critic_optimizer_epsilon", "optimizer_epsilon"),
    ("grad-norm clip, actor", "actor_grad_norm_clip", "grad_norm_clip_actor"),
    ("grad-norm clip, critics + mixers", "critic_grad_norm_clip", "grad_norm_clip_critic"),
    ("soft target tau", "target_tau", "target_update_tau"),
    ("critic updates per actor update", "policy_delay", "update_actor_targets_freq"),
    ("target noise sigma start", "target_sigma_start", "target_sigma_start"),
    ("target noise sigma finish", "target_sigma_finish", "target_sigma_finish"),
    ("target noise clip", "target_noise_clip", "target_noise_clipping"),
    ("target noise clock", "target_sigma_clock", "use_training_steps_to_compute_target_noise"),
    ("action penalty", "actions_regularization", "actions_regularization"),
    ("actor hidden units", "actor_hidden_dim", "hidden_dim"),
    ("critic hidden units", "critic_hidden_dim", "hidden_dim"),
    ("mixing embed", "mixer_args.mixing_embed_dim", "mixing_embed_dim"),
    ("hypernet layers", "mixer_args.hypernet_layers", "hypernet_layers"),
    ("hypernet embed", "mixer_args.hypernet_embed", "hypernet_embed"),
    ("uniform start steps", "start_steps", "start_steps"),
    ("exploration sigma start", "sigma_start", "sigma_start"),
    ("exploration sigma finish", "sigma_finish", "sigma_finish"),
]

# the thesis's value in our terms, where the two name it differently
THEIRS_AS_OURS: dict[str, Callable[[Any], Any]] = {
    "use_training_steps_to_compute_target_noise": lambda v: "critic_updates" if v else "env_steps",
    "actions_regularization": lambda v: 1e-3 if v else 0.0,  # its learners' fixed weight
}

LAUNCHER = '''\
"""One repetition of the thesis's training (its main.run_repetition) in this process.

    python thesis_launcher.py PEER_SRC CONFIG_JSON SEED OUT_DIR T_MAX
"""
import json, os, sys, types

import torch

peer_src, cfg_path, seed, out_dir, t_max = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
torch.set_num_threads(1)
torch.set_num_interop_threads(1)
with open(cfg_path) as f:
    config = json.load(f)
config["t_max"] = t_max
config["use_cuda"] = False
os.chdir(out_dir)  # utils/constant_paths.py makes ./results at import
sys.path.insert(0, peer_src)
# main.py star-imports utils.plot_results (matplotlib, seaborn) for the plots after all repetitions
sys.modules["utils.plot_results"] = types.ModuleType("utils.plot_results")
import main as thesis_main  # noqa: E402

thesis_main.run_repetition(config.copy(), out_dir, seed)  # as main.py's loop does for repetition `seed`
'''


def fail(msg: str) -> NoReturn:
    sys.exit(f"vs_thesis: {msg}")


def sh(cmd: list[str], **kw: Any) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=True, check=False, **kw)
    if r.returncode != 0:
        err = (r.stderr or r.stdout or b"").decode(errors="replace").strip().splitlines()[-1:] or [""]
        fail(f"{shlex.join(cmd)} failed ({r.returncode}): {err[0]}")
    return r


# ---------------------------------------------------------------- the thesis's code

def is_git_dir(path: str) -> bool:
    return subprocess.run(["git", "--git-dir", path, "rev-parse", "--git-dir"], capture_output=True,
                          check=False).returncode == 0


def peer_tree(peer_src: str | None, workdir: str) -> tuple[str, str]:
    """-> (a tree with src/ and configs/ of the thesis's repository, what is known of its commit).
    A given tree is used as it is; a git directory (given, or cloned into workdir) is archived at
    PEER_COMMIT into workdir (once)."""
    if peer_src is not None and os.path.isfile(os.path.join(peer_src, "src", "main.py")):
        if not os.path.isdir(os.path.join(peer_src, ".git")):
            return peer_src, f"{PEER_COMMIT[:7]} assumed ({peer_src} is not a git checkout)"
        head = sh(["git", "-C", peer_src, "rev-parse", "HEAD"]).stdout.decode().strip()
        return peer_src, head if head == PEER_COMMIT else f"{head} (NOT the pinned {PEER_COMMIT})"
    gitdir = peer_src or os.path.join(workdir, "repo.git")
    if peer_src is None and not is_git_dir(gitdir):
        print(f"cloning {PEER_URL} into {gitdir} (bare, blobs on demand)", flush=True)
        sh(["git", "clone", "--quiet", "--bare", "--filter=blob:none", PEER_URL, gitdir])
    if not is_git_dir(gitdir):
        fail(f"--peer-src {peer_src}: neither a tree with src/main.py nor a git directory")
    tree = os.path.join(workdir, f"tfm-{PEER_COMMIT[:7]}")
    if not os.path.isfile(os.path.join(tree, "src", "main.py")):
        print(f"extracting src/ and configs/ of {PEER_COMMIT[:7]} from {gitdir} into {tree}", flush=True)
        # the whole archive would need the gifs/ blobs, which some mirrors lack
        tar = sh(["git", "--git-dir", gitdir, "archive", PEER_COMMIT, "src", "configs"]).stdout
        shutil.rmtree(tree, ignore_errors=True)
        with tarfile.open(fileobj=io.BytesIO(tar)) as t:
            t.extractall(tree, filter="data")
    return tree, f"{PEER_COMMIT} (archived from {gitdir})"


def patch_copy(tree: str, dst: str, mujoco: bool = False) -> str:
    """tree/src copied to dst (replacing it), PATCHES (and with ``mujoco`` MUJOCO_PATCHES) applied and
    printed -> dst."""
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(os.path.join(tree, "src"), dst, ignore=shutil.ignore_patterns("__pycache__"))
    for rel, old, new, reason in PATCHES + (MUJOCO_PATCHES if mujoco else []):
        path = os.path.join(dst, rel)
        with open(path) as f:
            text = f.read()
        if text.count(old) != 1:
            fail(f"{path}: expected {old.strip()!r} once; is this TFM {PEER_COMMIT[:7]}?")
        with open(path, "w") as f:
            f.write(text.replace(old, new))
        print(f"patched {rel}: {old.strip()!r} -> {new.strip().splitlines()[0]!r}{' ...' if new.count(chr(10)) > 1 else ''}"
              f"\n    reason: {reason}")
    return dst


def load_peer_config(tree: str, rel: str = PEER_CONFIG) -> dict[str, Any]:
    if not os.path.isfile(os.path.join(tree, rel)):
        fail(f"{tree}: no {rel}; the tree needs configs/ as well as src/")
    with open(os.path.join(tree, rel)) as f:
        return json.load(f)


def completed_peer_config(tree: str, setup: Setup) -> dict[str, Any]:
    """The saved JSON of ``setup``, with the keys it lacks taken from the code's own files as its
    main.py merges them (``config/algs/<name>.yaml`` over ``config/default.yaml``; some files were
    written by an earlier code that had no such key) and ``setup.peer_env_fixes``; each printed."""
    import yaml

    saved = load_peer_config(tree, setup.peer_config)
    files = [os.path.join(tree, "src", "config", f) for f in ("default.yaml", f"algs/{saved['name']}.yaml")]
    defaults: dict[str, Any] = {}
    for path in files:
        with open(path) as f:
            defaults.update(yaml.safe_load(f))
    missing = {k: v for k, v in defaults.items() if k not in saved}
    if missing:
        print(f"{setup.peer_config} lacks {', '.join(f'{k}={v!r}' for k, v in missing.items())}: "
              f"taken from its code's config/default.yaml and config/algs/{saved['name']}.yaml")
    config = {**missing, **saved, "env_args": dict(saved["env_args"])}
    for key, (value, reason) in setup.peer_env_fixes.items():
        print(f"{setup.peer_config}: env_args.{key} {config['env_args'][key]!r} read as {value!r}: {reason}")
        config["env_args"][key] = value
    return config


def setup_peer(args: argparse.Namespace, mujoco: bool = False) -> tuple[str, str]:
    """Patched copy of the thesis's src/ under workdir/peer, importable in this process (cwd there,
    since some of its modules make ./results at import) -> (its src, the tree with its configs/)."""
    workdir = os.path.abspath(args.workdir)
    os.makedirs(workdir, exist_ok=True)
    tree, commit = peer_tree(args.peer_src, workdir)
    print(f"thesis code: {PEER_URL} at {commit}; tree {tree}")
    src = patch_copy(tree, os.path.join(workdir, "peer", "src"), mujoco)
    os.environ.update({k: v for k, v in RUN_ENV.items() if k.startswith(("SDL", "PYGAME"))})
    os.chdir(os.path.dirname(src))
    sys.path.insert(0, src)
    return src, tree


def our_config(overrides: dict[str, Any] | None = None, ours: tuple[str, str] = OUR_CONFIG) -> Any:
    from decomarl.config.loader import build_config
    from decomarl.config.view import FrozenConfig
    from decomarl.registry import load_components

    load_components()
    return FrozenConfig(build_config(*ours, {"seed": 0, "compile": False, **(overrides or {})}))


def our_env(cfg: Any) -> Any:
    from decomarl.registry import envs

    return envs.get(cfg.env).from_args(dict(cfg.env_args))


# ---------------------------------------------------------------- env

def slope_actions(state: np.ndarray) -> np.ndarray:
    """Pistons right of the ball up (+1), the others down (-1): the ball rolls to the left wall.
    The ball's place is read from the state's 'ball over piston i' flags."""
    n = state.shape[0]
    over = np.flatnonzero(state > 0.5)
    centre = over.mean() if over.size else (n - 1) / 2
    return np.where(np.arange(n) > centre, 1.0, -1.0).astype(np.float32).reshape(n, 1)


def max_abs(a: list[np.ndarray], b: list[np.ndarray]) -> float:
    n = min(len(a), len(b))
    if n == 0:
        return 0.0
    return float(np.abs(np.asarray(a[:n], np.float64) - np.asarray(b[:n], np.float64)).max())


def compare_episode(theirs: Any, ours: Any, seed: int, policy: str, steps: int, stored: Any = None) -> dict[str, Any]:
    """One episode on both envs, same seed, same actions (computed from our env) -> its record.
    ``stored``: the dtype the thesis's buffer keeps its observations and state in (MuJoCo's are
    float64 there, cast to float32 as they are stored; ours are float32 from the env)."""
    n, a_dim = ours.n_agents, ours.get_env_info().n_actions
    rng = np.random.default_rng([seed, 7])

    def their(x: Any) -> np.ndarray:
        return np.asarray(x, dtype=stored)

    obs_t, obs_o = [their(theirs.reset(seed))], [ours.reset(seed=seed)[0]]
    st_t, st_o = [their(theirs.get_state())], [ours.get_state()]
    rew_t: list[float] = []
    rew_o: list[float] = []
    flags_t: list[tuple[bool, bool]] = []
    flags_o: list[tuple[bool, bool]] = []
    for _ in range(steps):
        if policy == "random":
            a = rng.uniform(-1.0, 1.0, size=(n, a_dim)).astype(np.float32)
        else:
            a = slope_actions(st_o[-1])
        r_t, d_t, tr_t, _ = theirs.step(a.copy())
        r_o, d_o, tr_o, _ = ours.step(a.copy())
        obs_t.append(their(theirs.get_obs()))
        obs_o.append(ours.get_obs())
        st_t.append(their(theirs.get_state()))
        st_o.append(ours.get_state())
        rew_t.append(float(r_t))
        rew_o.append(float(r_o))
        flags_t.append((bool(d_t), bool(d_t or tr_t)))
        flags_o.append((bool(d_o), bool(d_o or tr_o)))
        if flags_t[-1][1] or flags_o[-1][1]:
            break
    same = (flags_t == flags_o and all(np.array_equal(x, y) for x, y in zip(obs_t, obs_o))
            and all(np.array_equal(x, y) for x, y in zip(st_t, st_o)) and rew_t == rew_o)
    return {"policy": policy, "seed": seed, "steps": (len(rew_t), len(rew_o)),
            "ret": (sum(rew_t), sum(rew_o)), "end": (flags_t[-1], flags_o[-1]),
            "d_obs": max_abs(obs_t, obs_o), "d_state": max_abs(st_t, st_o),
            "d_rew": max_abs([np.float64(r) for r in rew_t], [np.float64(r) for r in rew_o]),
            "flags_same": flags_t == flags_o, "match": same}


def end_name(flags: tuple[bool, bool]) -> str:
    return "terminated" if flags[0] else ("time cut" if flags[1] else "running")


# `env --setup`: the env of this `update` setup (its saved env_args, our env config)
ENV_SETUPS = {"pistonball": "pistonball", "swimmer_2x2": "swimmer_2x2_jad3", "swimmer_10x2": "swimmer_10x2_jad3"}


def cmd_env(args: argparse.Namespace) -> int:
    setup = SETUPS[ENV_SETUPS[args.setup]]
    _, tree = setup_peer(args, mujoco=setup.mujoco)
    peer_cfg = completed_peer_config(tree, setup) if setup.mujoco else load_peer_config(tree)
    from envs import REGISTRY as peer_envs  # the thesis's env registry

    cfg = our_config(ours=setup.ours)
    print(f"thesis env: {peer_cfg['env']} with env_args {peer_cfg['env_args']}")
    print(f"our env: {cfg.env} with env_args {dict(cfg.env_args)}")
    theirs = peer_envs[peer_cfg["env"]](**peer_cfg["env_args"])
    ours = our_env(cfg)
    info_t = theirs.get_env_info(types.SimpleNamespace(env_args=peer_cfg["env_args"]))
    info_o = ours.get_env_info()
    space = info_t["action_spaces"][0]
    facts = [("agents", info_t["n_agents"], info_o.n_agents), ("obs size", info_t["obs_shape"], info_o.obs_shape),
             ("state size", info_t["state_shape"], info_o.state_shape),
             ("episode limit", info_t["episode_limit"], info_o.episode_limit),
             ("action low", float(space.low[0]), info_o.action_low[0]),
             ("action high", float(space.high[0]), info_o.action_high[0])]
    print("\n| | thesis | ours |\n|---|---|---|")
    for what, t, o in facts:
        print(f"| {what} | {t} | {o} |")

    print("\n| policy | seed | steps thesis / ours | return thesis / ours | end thesis / ours "
          "| max abs diff obs | state | reward | identical |\n|---|---|---|---|---|---|---|---|---|")
    recs = []
    policies = ("random",) if setup.mujoco else ("random", "slope")  # the slope reads Pistonball's state
    steps = info_o.episode_limit
    for policy in policies:
        for seed in range(args.seed0, args.seed0 + args.episodes):
            r = compare_episode(theirs, ours, seed, policy, steps, np.float32 if setup.mujoco else None)
            recs.append(r)
            end = " / ".join(end_name(f) for f in r["end"])
            print(f"| {policy} | {seed} | {r['steps'][0]} / {r['steps'][1]} | {r['ret'][0]:.3f} / {r['ret'][1]:.3f} "
                  f"| {end} | {r['d_obs']:g} | {r['d_state']:g} | {r['d_rew']:g} | {'yes' if r['match'] else 'NO'} |",
                  flush=True)
    same = sum(r["match"] for r in recs)
    facts_same = all(t == o for _, t, o in facts)
    print(f"\n{same}/{len(recs)} episodes identical on every step (observations, state, reward, terminated, "
          f"episode over); env facts {'identical' if facts_same else 'DIFFER'}")
    for policy in policies:
        ends = [r for r in recs if r["policy"] == policy]
        k = sum(r["end"][0][0] for r in ends)
        print(f"  {policy}: {k}/{len(ends)} episodes terminated{'' if setup.mujoco else ' (ball at the wall)'}, "
              f"{sum(r['steps'][0] for r in ends)} steps compared")
    return 0 if same == len(recs) and facts_same else 1


# ---------------------------------------------------------------- update

class _QuietLogger:
    """What the thesis's Runner and learner call on their Logger, without files or TensorBoard."""

    def __init__(self) -> None:
        self.console_logger = logging.getLogger("vs_thesis.peer")
        self.console_logger.setLevel(logging.ERROR)

    def print_config(self, config: dict) -> None:
        pass

    def log_stat(self, key: str, value: Any, t: int) -> None:
        pass


def their_groups(net: Any) -> list[Any]:
    """The nets of one of the thesis's modules, by our group order: ``shared_but_first_*`` holds one
    for agent 0 and one for the others (our groups ``[[0], [1..N-1]]``), any other one net."""
    return list(net.agents) if hasattr(net, "agents") else [net]


def their_nets(theirs: Any) -> list[tuple[str, Any, list[Any], list[Any]]]:
    """(tag, actor, critic approximations, mixers) of the thesis's JAD3 (two approximations, two
    mixers) or FACMAC (one each) learner, online and target."""
    jad3 = hasattr(theirs, "mixer_1")

    def approximations(ctl: Any) -> list[Any]:
        return list(ctl.critic.critics) if jad3 else [ctl.critic]

    return [("", theirs.actor.agent, approximations(theirs.critic),
             [theirs.mixer_1, theirs.mixer_2] if jad3 else [theirs.mixer]),
            ("target ", theirs.target_actor.agent, approximations(theirs.target_critic),
             [theirs.target_mixer_1, theirs.target_mixer_2] if jad3 else [theirs.target_mixer])]


def layer_pairs(ours: Any, theirs: Any) -> list[tuple[str, Any, Any, Any]]:
    """(name, our weight (in, out), our bias, their nn.Linear) for every layer of both learners,
    online and target networks. Our grouped layers hold one slice per group, or per approximation
    and group (approximation-major)."""
    out = []
    mine = {"": (ours.mac, ours.critic, ours.mixer), "target ": (ours.target_mac, ours.target_critic, ours.target_mixer)}
    for tag, t_actor, t_approx, t_mixers in their_nets(theirs):
        o_mac, o_critic, o_mixer = mine[tag]
        for g, net in enumerate(their_groups(t_actor)):
            for name in ("fc1", "fc2", "fc3"):
                layer = getattr(o_mac.actor, name)
                out.append((f"{tag}actor[{g}].{name}", layer.weight[g], layer.bias[g], getattr(net, name)))
        for k, approx in enumerate(t_approx):
            nets = their_groups(approx)
            for g, net in enumerate(nets):
                for name in ("fc1", "fc2", "fc3"):
                    layer = getattr(o_critic, name)
                    i = k * len(nets) + g
                    out.append((f"{tag}critic{k + 1}[{g}].{name}", layer.weight[i], layer.bias[i], getattr(net, name)))
        for k, tm in enumerate(t_mixers):
            m = o_mixer
            for name, layer, theirs_l in (
                    ("hyper_w1.0", m.hyper_w1.layers[0], tm.hyper_w_1[0]), ("hyper_w1.1", m.hyper_w1.layers[1], tm.hyper_w_1[2]),
                    ("hyper_w2.0", m.hyper_w2.layers[0], tm.hyper_w_final[0]),
                    ("hyper_w2.1", m.hyper_w2.layers[1], tm.hyper_w_final[2]),
                    ("hyper_b1", m.hyper_b1.layers[0], tm.hyper_b_1),
                    ("V.0", m.hyper_b2.layers[0], tm.V[0]), ("V.1", m.hyper_b2.layers[1], tm.V[2])):
                out.append((f"{tag}mixer{k + 1}.{name}", layer.weight[k], layer.bias[k], theirs_l))
    return out


def their_modules(theirs: Any) -> list[Any]:
    return [m for _, actor, approx, mixers in their_nets(theirs) for m in (actor, *approx, *mixers)]


def our_learner(setup: Setup, seed: int, overrides: dict[str, Any]) -> Any:
    """Our learner of ``setup``, its targets perturbed (so targets != online networks, and a
    wrong-network bug shows)."""
    import torch
    from decomarl.registry import controllers, learners

    cfg = our_config({"seed": seed, **overrides}, setup.ours)
    info = our_env(cfg).get_env_info()
    torch.manual_seed(seed)
    ours = learners.get(cfg.learner)(controllers.get(cfg.mac)(info, cfg), info, cfg)
    g = torch.Generator().manual_seed(seed + 5)
    with torch.no_grad():
        for w in (ours.target_actor_weights, ours.target_critic_weights):
            w.flat.add_(0.05 * torch.randn(w.flat.shape, generator=g))
    return ours


def build_pair(setup: Setup, peer_cfg: dict[str, Any], seed: int,
               overrides: dict[str, Any]) -> tuple[Any, Any, Any, list]:
    """-> (our learner, their Runner, their learner, layer pairs), our weights copied into theirs."""
    import torch

    # the thesis's Runner: builds its env info, scheme and learner as for training
    from runners.runner import Runner

    ours = our_learner(setup, seed, overrides)
    config = copy.deepcopy(peer_cfg)
    config["use_cuda"] = False
    runner = Runner(config, _QuietLogger(), os.getcwd())
    theirs = runner.learner
    pairs = layer_pairs(ours, theirs)
    covered = {id(p[3].weight) for p in pairs} | {id(p[3].bias) for p in pairs}
    params = {id(p) for m in their_modules(theirs) for p in m.parameters()}
    n_ours = sum(p[1].numel() + p[2].numel() for p in pairs)
    n_flat = sum(w.flat.numel() for w in (ours.actor_weights, ours.critic_weights, ours.target_actor_weights,
                                          ours.target_critic_weights))
    if covered != params or n_ours != n_flat:
        fail(f"the layer map covers {len(covered)} of their {len(params)} tensors and {n_ours} of our {n_flat} values")
    with torch.no_grad():
        for _, w, b, lin in pairs:
            lin.weight.copy_(w.t())
            lin.bias.copy_(b)
    return ours, runner, theirs, pairs


def max_rel_diff(pairs: list) -> tuple[float, str]:
    """Largest |theirs - ours| / max|theirs| over every tensor -> (value, tensor)."""
    worst, where = 0.0, ""
    for name, w, b, lin in pairs:
        for part, mine, th_p in (("weight", w.t(), lin.weight), ("bias", b, lin.bias)):
            d = ((th_p - mine).abs().max() / (th_p.abs().max() + 1e-12)).item()
            if d > worst:
                worst, where = d, f"{name}.{part}"
    return worst, where


def shown(k: int, setup: Setup, n: int) -> bool:
    """Rows of the per-update table: the first 12, the first of each t_env, every 100th, the last."""
    return k < 12 or k % setup.updates_per_step == 0 or (k + 1) % 100 == 0 or k == n - 1


def random_batch(setup: Setup, rng: Any, info: Any, b: int, dtype: Any, target_noise: bool) -> dict[str, Any]:
    """One batch of ``b`` random transitions for ``setup``'s env, the N(0, 1) draw of its target
    noise (``target_noise``) and slot 1's junk (the next transition's actions, reward and
    terminated: stored by the thesis's buffer, read by neither learner)."""
    import torch

    n, o_dim, s_dim, a_dim = info.n_agents, info.obs_shape, info.state_shape, info.n_actions

    def flags(*shape: int, p: float) -> torch.Tensor:
        return (torch.rand(*shape, generator=rng) < p).to(dtype)

    x: dict[str, Any] = {}
    if setup.mujoco:  # joint angles and velocities, x-velocity rewards; the env only ends by time
        x["obs"], x["nobs"] = torch.randn(b, n, o_dim, generator=rng), torch.randn(b, n, o_dim, generator=rng)
        x["st"], x["nst"] = torch.randn(b, s_dim, generator=rng), torch.randn(b, s_dim, generator=rng)
        x["act"] = torch.rand(b, n, a_dim, generator=rng) * 2 - 1
        x["rew"] = torch.randn(b, generator=rng)
        x["term"] = torch.zeros(b, dtype=dtype)
    else:  # Pistonball: 0/1 flags
        x["obs"], x["nobs"] = flags(b, n, o_dim, p=0.3), flags(b, n, o_dim, p=0.3)
        x["st"], x["nst"] = flags(b, s_dim, p=0.2), flags(b, s_dim, p=0.2)
        x["act"] = torch.rand(b, n, a_dim, generator=rng) * 2 - 1
        x["rew"] = torch.randn(b, generator=rng) * 5
        x["term"] = flags(b, p=0.1)
    x["z"] = torch.randn(b, n, a_dim, generator=rng) if target_noise else None
    x["junk"] = torch.rand(b, n, a_dim, generator=rng), torch.randn(b, generator=rng), flags(b, p=0.5)
    return x


def our_batch(x: dict[str, Any]) -> Any:
    from decomarl.components.transition_buffer import TransitionBatch

    # terminated as float32 on our side too: theirs casts it with .float(), so γ·(1 − d) is float32 there
    return TransitionBatch(x["obs"], x["st"], x["act"], x["rew"], x["term"].float(), x["nobs"], x["nst"])


def our_noise(ours: Any, z: Any, scale: float) -> Callable[[Any, int], Any]:
    """Our target noise from the draw ``z``: clip(z·σ_target,t) x ``scale``, σ from our schedule."""
    clip = float(ours.cfg.target_noise_clip)
    return lambda batch, t: (z * ours.target_sigma_now(t)).clamp(-clip, clip) * scale


def t_env_of(setup: Setup, args: argparse.Namespace, k: int) -> int:
    return (setup.t_env if args.t_env is None else args.t_env) + setup.t_env_step * (k // setup.updates_per_step)


def ours_against_ours(setup: Setup, args: argparse.Namespace, n_updates: int) -> list[tuple[int, float]]:
    """How far a difference of one unit in the last place grows here: two of our learners, the
    second's weights (online and target) x (1 + 2^-52), the same batches and draws as the check.
    -> (update, largest relative difference over our parameter tensors) at the ``shown`` rows."""
    import torch

    torch.set_default_dtype(getattr(torch, args.dtype))
    a, b = (our_learner(setup, args.seed, setup.overrides) for _ in range(2))
    flats = ("actor_weights", "critic_weights", "target_actor_weights", "target_critic_weights")
    with torch.no_grad():
        for name in flats:
            getattr(b, name).flat.mul_(1 + 2.0 ** -52)
    modules = ("mac", "critic", "mixer", "target_mac", "target_critic", "target_mixer")
    tensors = [(p, q) for m in modules for p, q in zip(getattr(a, m).parameters(), getattr(b, m).parameters())]
    rng = torch.Generator().manual_seed(args.seed + 1)
    target_noise = a.cfg.learner == "jad3"
    rows = []
    for k in range(n_updates):
        x = random_batch(setup, rng, a.info, args.batch_size, torch.get_default_dtype(), target_noise)
        for lrn in (a, b):
            if target_noise:
                lrn.target_noise = our_noise(lrn, x["z"], 1.0)
            lrn.train(our_batch(x), t_env=t_env_of(setup, args, k))
        if shown(k, setup, n_updates):
            rows.append((k + 1, max(((p - q).abs().max() / (p.abs().max() + 1e-12)).item() for p, q in tensors)))
    return rows


def run_updates(setup: Setup, peer_cfg: dict[str, Any], args: argparse.Namespace, n_updates: int,
                noise_scale: float, overrides: dict[str, Any],
                label: str) -> tuple[float, list[tuple[int, float]], list[float]]:
    """``n_updates`` updates of both learners on the same batches and target-noise draws (ours
    scaled by ``noise_scale``, our config with ``overrides``); prints the parameter difference
    after each (``shown`` rows) -> (the largest, (update, difference) of the rows, every update's)."""
    import torch

    from components.episode_buffer import EpisodeBatch  # the thesis's

    dtype = getattr(torch, args.dtype)
    torch.set_default_dtype(dtype)  # both learners' weights, and the batches, in this precision
    ours, runner, theirs, pairs = build_pair(setup, peer_cfg, args.seed, overrides)
    # its EpisodeBatch stores float32 unless the scheme says otherwise
    scheme = {k: {**v, "dtype": dtype} if v.get("dtype", torch.float32) == torch.float32 else v
              for k, v in runner.scheme.items()}
    b = args.batch_size
    jad3 = hasattr(theirs.target_actor, "target_action_noising")
    rng = torch.Generator().manual_seed(args.seed + 1)
    d0, _ = max_rel_diff(pairs)
    print(f"\n{label}: {len(pairs)} layers ({2 * len(pairs)} tensors) compared; "
          f"before the first update {d0:.1e}\n\n| update | t_env | actor + targets stepped (thesis / ours) "
          f"| max rel param diff | where |\n|---|---|---|---|---|")
    worst, rows, every = 0.0, [], []
    for k in range(n_updates):
        t_env = t_env_of(setup, args, k)
        x = random_batch(setup, rng, ours.info, b, dtype, jad3)
        if jad3:  # one N(0, 1) draw; each side scales it by its own σ_target schedule and clips it
            ours.target_noise = our_noise(ours, x["z"], noise_scale)
            gauss = theirs.target_actor.target_action_noising
            gauss.generate_noise = lambda a, t, z=x["z"], gauss=gauss: z.reshape(a.shape) * gauss.schedule.eval(t)
        junk_a, junk_r, junk_d = x["junk"]
        eb = EpisodeBatch(scheme, runner.groups, b, 2, preprocess=runner.preprocess, device="cpu")
        eb.update({"obs": torch.stack([x["obs"], x["nobs"]], 1), "state": torch.stack([x["st"], x["nst"]], 1),
                   "actions": torch.stack([x["act"], junk_a], 1),
                   "reward": torch.stack([x["rew"], junk_r], 1).unsqueeze(-1),
                   "terminated": torch.stack([x["term"], junk_d], 1).unsqueeze(-1).to(torch.uint8)}, ts=slice(0, 2))
        eb = eb[:, :eb.max_t_filled()]  # as its Trainer does
        their_actor_step = theirs.training_steps % getattr(theirs, "update_actor_targets_freq", 1) == 0
        stats = ours.train(our_batch(x), t_env=t_env)
        theirs.train(eb, t_env)
        d, where = max_rel_diff(pairs)
        worst = max(worst, d)
        every.append(d)
        if shown(k, setup, n_updates):
            rows.append((k + 1, d))
            stepped = f"{'yes' if their_actor_step else 'no'} / {'yes' if 'actor_loss' in stats else 'no'}"
            print(f"| {k + 1} | {t_env} | {stepped} | {d:.2e} | {where} |", flush=True)
    return worst, rows, every


def print_settings(cfg: Any, peer_cfg: dict[str, Any]) -> None:
    """The settings both learners read, side by side (rows of keys our learner lacks are left out)."""
    print("\n| setting | ours | thesis | same |\n|---|---|---|---|")
    for what, o_key, t_key in SETTINGS:
        o: Any = cfg
        for part in o_key.split("."):
            o = o.get(part) if o is not None else None
        if o is None and o_key.endswith("_optimizer_epsilon"):  # null: the one optimizer_epsilon
            o = cfg.optimizer_epsilon
        t = peer_cfg.get(t_key)
        if o is None:  # a key of the other learner (FACMAC has no target noise or delay)
            continue
        t = THEIRS_AS_OURS.get(t_key, lambda v: v)(t)
        print(f"| {what} | {o} | {t} | {'yes' if o == t else 'NO'} |")
    print(f"| actor / critic groups | {cfg.actor_groups} / {cfg.critic_groups} | {peer_cfg['agent']} / "
          f"{peer_cfg['critic']} | |")
    if cfg.learner == "jad3":
        print(f"| actor update | {cfg.actor_update}, min over critics {cfg.actor_min} | joint Qs "
              f"{peer_cfg['update_actor_with_joint_qs']}, min {peer_cfg['use_min_to_update_actor']} | |")


@dataclass
class SetupResult:
    """What ``update`` found for one setup."""
    updates: int
    worst: float  # largest difference, ours against the thesis's
    within_tol: int  # the last update up to which every update was within --tol
    judged: int  # the updates judged: while the rounding reference stays below tol / REF_FACTOR
    worst_ref: float | None  # largest difference of the rounding reference
    controls: list[tuple[str, float]]
    tol: float

    @property
    def ok(self) -> bool:
        return self.judged >= 1 and self.within_tol >= self.judged and all(c > self.tol for _, c in self.controls)


# the check is judged over the updates where rounding alone (the reference) stays this far below --tol
REF_FACTOR = 100.0


def check_setup(name: str, tree: str, args: argparse.Namespace) -> SetupResult:
    """The check, the rounding reference and the negative controls of one setup."""
    setup = SETUPS[name]
    print(f"\n## {name}\n")
    peer_cfg = completed_peer_config(tree, setup)
    cfg = our_config(setup.overrides, setup.ours)
    changed = f" with {', '.join(f'{k}={v!r}' for k, v in setup.overrides.items())} (the saved file's)" if setup.overrides else ""
    print(f"ours: --config={setup.ours[0]} --env-config={setup.ours[1]} (compile: false){changed}; "
          f"thesis: {setup.peer_config}")
    print_settings(cfg, peer_cfg)
    n_updates = args.updates or setup.updates
    worst, rows, every = run_updates(setup, peer_cfg, args, n_updates, args.perturb_noise, setup.overrides,
                                     f"check (our target noise x {args.perturb_noise:g})" if cfg.learner == "jad3" else "check")
    within = next((k for k, d in enumerate(every, 1) if d > args.tol), n_updates + 1) - 1
    print(f"\ncheck: largest relative difference {worst:.2e} over {n_updates} updates "
          f"({'within' if worst <= args.tol else 'ABOVE'} the tolerance {args.tol:g}"
          f"{'' if worst <= args.tol else f' after update {within}'})")
    worst_ref, judged = None, n_updates
    if args.rounding_reference:
        ref = dict(ours_against_ours(setup, args, n_updates))
        judged = next((k_prev for (k_prev, _), (k, _) in zip([(0, 0.0)] + rows, rows)
                       if ref[k] > args.tol / REF_FACTOR), n_updates)
        print(f"\nrounding reference: our learner against itself, one copy's weights x (1 + 2^-52), the same "
              f"batches and draws; judged: the updates while it stays within {args.tol / REF_FACTOR:g} "
              f"(through update {judged})\n\n| update | ours against the thesis's | ours against ours, 1 ulp apart "
              f"|\n|---|---|---|")
        for k, d in rows:
            print(f"| {k} | {d:.2e} | {ref[k]:.2e} |")
        worst_ref = max(ref.values())
    controls = [(what, 1.0, {**setup.overrides, **o}) for what, o in setup.controls]
    if cfg.learner == "jad3" and args.control_noise != 1.0:
        controls.insert(0, (f"our target noise x {args.control_noise:g}", args.control_noise, setup.overrides))
    results = []
    for what, scale, overrides in controls:
        c, _, _ = run_updates(setup, peer_cfg, args, min(n_updates, args.control_updates), scale, overrides,
                           f"negative control ({what})")
        results.append((what, c))
        print(f"\nnegative control ({what}): largest relative difference {c:.2e} "
              f"({'above the tolerance, as it must be' if c > args.tol else 'NOT above the tolerance: the check is blind'})")
    return SetupResult(n_updates, worst, within, judged, worst_ref, results, args.tol)


def cmd_update(args: argparse.Namespace) -> int:
    import torch

    torch.set_num_threads(1)
    _, tree = setup_peer(args, mujoco=any(SETUPS[s].mujoco for s in args.setup))
    results = {name: check_setup(name, tree, args) for name in args.setup}
    print(f"\n| setup | updates | largest relative difference | within {args.tol:g} through update "
          f"| ours against ours, 1 ulp apart: largest | judged through update | negative controls | pass "
          f"|\n|---|---:|---:|---:|---:|---:|---|---|")
    for name, r in results.items():
        ref = "not run" if r.worst_ref is None else f"{r.worst_ref:.2e}"
        controls = "; ".join(f"{w}: {c:.2e}" for w, c in r.controls) or "none"
        print(f"| {name} | {r.updates} | {r.worst:.2e} | {r.within_tol} | {ref} | {r.judged} | {controls} | "
              f"{'yes' if r.ok else 'NO'} |")
    return 0 if all(r.ok for r in results.values()) else 1


# ---------------------------------------------------------------- train

def pydeps(workdir: str) -> str:
    """workdir/pydeps with PYDEPS (pip --target, no deps; made once) -> its path."""
    target = os.path.join(workdir, "pydeps")
    marker = os.path.join(target, "vs_thesis-requirements.txt")
    want = "\n".join(PYDEPS) + "\n"
    if os.path.exists(marker):
        with open(marker) as f:
            if f.read() == want:
                return target
    print(f"installing {' '.join(PYDEPS)} into {target} (pip --target, once)", flush=True)
    shutil.rmtree(target, ignore_errors=True)
    sh([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", target, *PYDEPS])
    with open(marker, "w") as f:
        f.write(want)
    return target


def cmd_train(args: argparse.Namespace) -> int:
    workdir, out = os.path.abspath(args.workdir), os.path.abspath(args.out)
    os.makedirs(workdir, exist_ok=True)
    dirs = {s: os.path.join(out, f"s{s}") for s in args.seeds}
    busy = [d for d in dirs.values() if os.path.isdir(d) and os.listdir(d)]
    if busy:
        fail(f"{', '.join(busy)} not empty; pick another --out")
    tree, commit = peer_tree(args.peer_src, workdir)
    print(f"thesis code: {PEER_URL} at {commit}; tree {tree}")
    src = os.path.join(out, "peer_src")  # next to the runs: what ran stays with them
    if os.path.isfile(os.path.join(src, "main.py")):  # an earlier train into this --out may still run from it
        print(f"reusing the patched copy {src} (made by an earlier train into this --out)")
    else:
        patch_copy(tree, src)
    cfg_path = os.path.join(out, os.path.basename(PEER_CONFIG))
    with open(cfg_path, "w") as f:
        json.dump(load_peer_config(tree), f, indent=4)
    deps = pydeps(workdir)
    launcher = os.path.join(out, "thesis_launcher.py")
    with open(launcher, "w") as f:
        f.write(LAUNCHER)
    env = {**os.environ, **RUN_ENV, "PYTHONPATH": deps + (os.pathsep + os.environ["PYTHONPATH"]
                                                          if os.environ.get("PYTHONPATH") else "")}
    print(f"config: {PEER_CONFIG} with t_max {args.t_max}, use_cuda false; {len(args.seeds)} seed(s), "
          f"{args.jobs} at a time")
    print(f"env: {' '.join(f'{k}={v}' for k, v in RUN_ENV.items())} PYTHONPATH={env['PYTHONPATH']}")

    def start(s: int) -> tuple[subprocess.Popen, float]:
        os.makedirs(dirs[s], exist_ok=True)
        cmd = ["nice", "-n", str(args.nice), sys.executable, launcher, src, cfg_path, str(s), dirs[s], str(args.t_max)]
        print(f"seed {s}: {shlex.join(cmd)}  (logs {dirs[s]}/stdout.log, stderr.log)", flush=True)
        with open(os.path.join(dirs[s], "stdout.log"), "w") as so, open(os.path.join(dirs[s], "stderr.log"), "w") as se:
            return subprocess.Popen(cmd, stdout=so, stderr=se, env=env, cwd=dirs[s]), time.perf_counter()

    pending, running, rcs = list(args.seeds), {}, {}
    while pending or running:
        while pending and len(running) < args.jobs:
            s = pending.pop(0)
            running[s] = start(s)
        time.sleep(1.0)
        for s, (p, t0) in list(running.items()):
            if p.poll() is not None:
                rcs[s] = p.returncode
                del running[s]
                print(f"seed {s}: exit {p.returncode} after {time.perf_counter() - t0:.0f} s", flush=True)
                if p.returncode:
                    with open(os.path.join(dirs[s], "stderr.log")) as f:
                        print("\n".join(f.read().strip().splitlines()[-10:]), file=sys.stderr)
    print()
    summarise([dirs[s] for s in args.seeds], args.threshold, args.by)
    return 0 if not any(rcs.values()) else 1


# ---------------------------------------------------------------- summarise

DATE_PREFIX = "Current date is "


def read_json(path: str, tries: int = 5) -> Any:
    """A JSON file the thesis's Logger may be rewriting right now (it truncates, then writes)."""
    for i in range(tries):
        try:
            with open(path) as f:
                return json.load(f)
        except json.JSONDecodeError:
            if i == tries - 1:
                raise
            time.sleep(0.2)


def run_times(d: str) -> tuple[float | None, bool]:
    """-> (seconds from the run's start to its end, or to its newest file while unfinished; whether
    finished). Read from the date lines its Logger writes at the start and at the end."""
    path = os.path.join(d, "console_otput.txt")  # (sic)
    if not os.path.exists(path):
        return None, False
    with open(path) as f:
        lines = [ln.strip() for ln in f if ln.strip()]
    dates = [datetime.strptime(ln[len(DATE_PREFIX):], "%d/%m/%Y and current time is %H:%M:%S")
             for ln in lines if ln.startswith(DATE_PREFIX)]
    if not dates:
        return None, False
    finished = len(dates) >= 2 and lines[-1].startswith(DATE_PREFIX)
    if finished:
        return (dates[-1] - dates[0]).total_seconds(), True
    newest = max(os.path.getmtime(os.path.join(d, f)) for f in os.listdir(d))
    return newest - dates[0].timestamp(), False  # both local time


def run_dirs(paths: list[str]) -> list[str]:
    """Each path itself when it holds a run (metrics.json), else its sub-directories that do."""
    out = []
    for p in paths:
        if os.path.isfile(os.path.join(p, "metrics.json")):
            out.append(p)
        else:
            out += sorted(d for d in glob.glob(os.path.join(p, "*")) if os.path.isfile(os.path.join(d, "metrics.json")))
    return out


def condensed(phases: list[tuple[int, float]], per_line: int = 10) -> list[str]:
    cells = [f"{t / 1000:.1f}k:{v:.0f}" for t, v in phases]
    return ["  ".join(cells[i:i + per_line]) for i in range(0, len(cells), per_line)]


def summarise(paths: list[str], threshold: float, by: int) -> int:
    dirs = run_dirs(paths)
    if not dirs:
        print(f"no run directories (with metrics.json) in {' '.join(paths)}")
        return 1
    rows = []
    for d in dirs:
        m = read_json(os.path.join(d, "metrics.json"))
        c = read_json(os.path.join(d, "config.json")) if os.path.exists(os.path.join(d, "config.json")) else {}
        t = m.get("test_return_mean", {"steps": [], "values": []})
        phases = list(zip(t["steps"], t["values"]))
        wall, finished = run_times(d)
        first = next((s for s, v in phases if v >= threshold), None)
        rows.append({"dir": d, "seed": c.get("seed", "?"), "t_max": c.get("t_max"), "phases": phases,
                     "first": first, "wall": wall, "finished": finished})
        print(f"== {d}: seed {c.get('seed', '?')}, t_max {c.get('t_max')}, "
              f"{'finished' if finished else 'PARTIAL (running, or stopped)'}; test return (t_env:return)")
        for line in condensed(phases) or ["(no test phase yet)"]:
            print(f"   {line}")
    print(f"\n| run | seed | status | last test t_env | final | best (t_env) | first t_env >= {threshold:g} "
          "| wall-clock s |\n|---|---|---|---|---|---|---|---|")
    for r in rows:
        ph = r["phases"]
        wall = "n/a" if r["wall"] is None else f"{r['wall']:.0f}" + ("" if r["finished"] else " so far")
        if not ph:
            print(f"| {r['dir']} | {r['seed']} | {'done' if r['finished'] else 'partial'} | - | - | - | - | {wall} |")
            continue
        best = max(ph, key=lambda p: p[1])
        first = "never" if r["first"] is None else str(r["first"])
        print(f"| {r['dir']} | {r['seed']} | {'done' if r['finished'] else 'partial'} | {ph[-1][0]} | {ph[-1][1]:.2f} "
              f"| {best[1]:.2f} ({best[0]}) | {first} | {wall} |")
    hit = sum(r["first"] is not None and r["first"] <= by for r in rows)
    open_ = sum(not r["finished"] and (r["first"] is None or r["first"] > by)
                and (not r["phases"] or r["phases"][-1][0] < by) for r in rows)
    short = sum(r["finished"] and (r["t_max"] or 0) < by for r in rows)
    note = [f"{open_} partial run(s) not yet at t_env {by}"] if open_ else []
    note += [f"{short} run(s) with t_max below {by}"] if short else []
    print(f"\nreached {threshold:g} by t_env {by}: {hit}/{len(rows)} runs" + (f" ({'; '.join(note)})" if note else ""))
    return 0


def cmd_summarise(args: argparse.Namespace) -> int:
    return summarise(args.dirs, args.threshold, args.by)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    peer = argparse.ArgumentParser(add_help=False)
    peer.add_argument("--peer-src", default=None,
                      help="the thesis's repository: a tree with src/ and configs/ at the pinned commit, or a git "
                           "directory (else cloned into --workdir)")
    peer.add_argument("--workdir", default="/tmp/decomarl_bench/thesis", help="clone, extracted tree, patched copy, pydeps")
    score = argparse.ArgumentParser(add_help=False)
    score.add_argument("--threshold", type=float, default=THRESHOLD, help="test return counted as solved")
    score.add_argument("--by", type=int, default=BY_T, help="t_env by which a run counts as reaching it")

    e = sub.add_parser("env", parents=[peer], help="the two envs, step by step")
    e.add_argument("--setup", choices=list(ENV_SETUPS), default="pistonball", help="which env")
    e.add_argument("--episodes", type=int, default=8, help="episodes per policy (random, slope)")
    e.add_argument("--seed0", type=int, default=0, help="first episode seed")
    u = sub.add_parser("update", parents=[peer], help="the two learners, update by update")
    u.add_argument("--setup", nargs="+", choices=list(SETUPS), default=["pistonball"],
                   help="saved configurations to compare (each against ours), one after the other")
    u.add_argument("--updates", type=int, default=None,
                   help="K updates (default: the setup's; Pistonball 12, Swimmer 1,010)")
    u.add_argument("--control-updates", type=int, default=12, help="updates of each negative control")
    u.add_argument("--rounding-reference", action=argparse.BooleanOptionalAction, default=True,
                   help="also run our learner against itself, one copy's weights 1 ulp off, over the same updates: "
                        "how far rounding differences grow by themselves; the check is judged (within --tol) over "
                        f"the updates where that stays within tol / {REF_FACTOR:g} (default: on)")
    u.add_argument("--t-env", type=int, default=None,
                   help="t_env of the first update (default: the setup's; Pistonball 5000, 125 more per update; "
                        "Swimmer 16000, 8000 more per 1,000 updates)")
    u.add_argument("--batch-size", type=int, default=100)
    u.add_argument("--seed", type=int, default=0, help="initial weights and batches")
    u.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                   help="weights and batches on both sides")
    u.add_argument("--tol", type=float, default=None,
                   help="largest relative parameter difference accepted (default 1e-10 in float64, 1e-5 in float32)")
    u.add_argument("--perturb-noise", type=float, default=1.0,
                   help="scale our target noise in the check (1: the real check; anything else must fail)")
    u.add_argument("--control-noise", type=float, default=0.5,
                   help="our target noise scale in the negative control (1: no control)")
    t = sub.add_parser("train", parents=[peer, score], help="the thesis's own training, one seed per process")
    t.add_argument("--seeds", type=int, nargs="+", required=True, help="its repetition indices (seed 0 + s)")
    t.add_argument("--t-max", type=int, default=30000)
    t.add_argument("--out", required=True, help="runs go to OUT/s<seed>, with the patched code in OUT/peer_src")
    t.add_argument("--jobs", type=int, default=1, help="seeds run at the same time")
    t.add_argument("--nice", type=int, default=10)
    s = sub.add_parser("summarise", parents=[score], help="test returns of thesis runs")
    s.add_argument("dirs", nargs="+", help="run directories, or directories holding them")
    args = p.parse_args()
    if args.cmd == "update" and args.tol is None:
        args.tol = 1e-10 if args.dtype == "float64" else 1e-5

    t0 = time.perf_counter()
    commands: dict[str, Callable[[argparse.Namespace], int]] = {
        "env": cmd_env, "update": cmd_update, "train": cmd_train, "summarise": cmd_summarise}
    rc = commands[args.cmd](args)
    print(f"\n{args.cmd}: {time.perf_counter() - t0:.1f} s, exit {rc}")
    sys.exit(rc)


if __name__ == "__main__":
    main()
