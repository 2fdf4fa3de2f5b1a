"""QMIX throughput side by side: DecoMARL against EPyMARL on 15-piston Pistonball, flag observations.

    .venv/bin/python bench/vs_epymarl.py [--peer-src DIR] [--t-max 20000] [--rounds 2]

EPyMARL runs at a pinned commit, from ``--peer-src`` (a checkout or an extracted archive) or else
cloned into ``--workdir``, with a venv of its own there (made once, then reused: torch 2.13.0 and the
numpy / gymnasium / pettingzoo / pymunk / pygame-ce / sacred / PyYAML versions of the venv running
this script). Its env is ``pistonflags.py`` (``--pistonflags``), a Gymnasium env with the 4 flags
per piston that DecoMARL's pistonball adapter builds, made by EPyMARL's ``gymma`` wrapper through
the id ``pistonflags:pistonflags-v0``. One patch is applied to a copy of EPyMARL's ``src/``: the
module-level ``smaclite`` import in ``envs/__init__.py`` becomes optional; an env config
``config/envs/pistonflags_bench.yaml`` is added to the copy. What still differs: EPyMARL's mixer
sees gymma's state, all observations concatenated (60 values), DecoMARL's its adapter's state (the
15 'ball over me' flags); gym.make adds its checker and order wrappers on EPyMARL's side.

Both sides run QMIX with the settings in SHARED (GRU of 64 units, one network for all pistons, last
action in, no agent id, 3 actions per piston, batch of 32 episodes, one update per episode, hard
target copies every 200 updates, ...), one torch thread, no checkpoints, no TensorBoard. Rounds
alternate EPyMARL then DecoMARL, each run in its own process under a small launcher that times the
runner's episodes (training and test apart) and ``QLearner.train``:

    env steps/s   training env steps / (span - test-episode time), the span running from the start
                  of the first episode to the end of the last episode or update (setup left out)
    collect/s     training env steps / time inside the runner's training episodes
    ms/update     time inside QLearner.train / updates (and the median update, which leaves out
                  the slower first ones)

The table gives each side's median over the rounds and the ratio DecoMARL / EPyMARL.
"""
from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import math
import os
import platform
import shlex
import shutil
import statistics
import subprocess
import sys
from typing import Any, NoReturn

import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEER_URL = "https://github.com/uoe-agents/epymarl"
PEER_COMMIT = "cbc38c09588064eab978501d0f12c2cf58fa7fc2"
ENV_ID = "pistonflags:pistonflags-v0"  # gymnasium imports module `pistonflags`, which registers the id
N_PISTONS, MAX_CYCLES, TIME_PENALTY = 15, 125, -0.25

# the peer venv: torch first (a bare `torch` would pull a CUDA build), then these at our versions
PEER_TORCH = ["torch==2.13.0", "setuptools<82"]
PEER_MIRRORED = ["numpy", "gymnasium", "pettingzoo", "pymunk", "pygame-ce", "sacred", "PyYAML"]

# (what, DecoMARL key, EPyMARL key, value); None: the side has no such key (noted in `what`)
SHARED: list[tuple[str, str | None, str | None, Any]] = [
    ("GRU units", "hidden_dim", "hidden_dim", 64),
    ("recurrent agent (DecoMARL's rnn agent is always a GRU)", None, "use_rnn", True),
    ("last action in the observation", "obs_last_action", "obs_last_action", True),
    ("agent id in the observation", "obs_agent_id", "obs_agent_id", False),
    ("own observation in the state", None, "obs_individual_obs", False),
    ("learning rate", "lr", "lr", 0.001),
    ("gradient-norm clip", "grad_norm_clip", "grad_norm_clip", 50.0),
    ("discount", "gamma", "gamma", 0.99),
    ("epsilon start", "epsilon_start", "epsilon_start", 1.0),
    ("epsilon finish", "epsilon_finish", "epsilon_finish", 0.05),
    ("epsilon anneal (env steps)", "epsilon_anneal_time", "epsilon_anneal_time", 30000),
    ("double Q", "double_q", "double_q", True),
    ("hard target copy every N updates", "target_update_interval", "target_update_interval_or_tau", 200),
    ("mixing embed", "mixer_args.mixing_embed_dim", "mixing_embed_dim", 32),
    ("hypernet layers", "mixer_args.hypernet_layers", "hypernet_layers", 1),
    ("standardise rewards", "standardise_rewards", "standardise_rewards", False),
    ("standardise returns", None, "standardise_returns", False),
    ("envs in parallel", "batch_size_run", "batch_size_run", 1),
    ("test episodes per test phase", "test_nepisode", "test_nepisode", 1),
    ("env steps between test phases (tests: start, and DecoMARL's final one)",
     "test_interval", "test_interval", 10 ** 9),
    ("save checkpoints", "save_model", "save_model", False),
    ("TensorBoard", "use_tensorboard", "use_tensorboard", False),
]
DECO_ONLY = {"runner": "episode", "mac": "discrete", "agent": "rnn", "agent_groups": "shared",
             "mixer": "qmix", "target_update_mode": "hard", "td_lambda": 0.0, "updates_per_round": 0,
             "update_schedule": "round", "learning_starts": 0, "use_tqdm": False, "torch_threads": 1,
             "env_args.n_pistons": N_PISTONS, "env_args.n_actions": 3, "env_args.max_cycles": MAX_CYCLES,
             "env_args.time_penalty": TIME_PENALTY}
PEER_ONLY = {"runner": "episode", "mac": "basic_mac", "agent": "rnn", "mixer": "qmix",
             "learner": "q_learner", "use_cuda": False, "use_wandb": False, "common_reward": True,
             "reward_scalarisation": "mean"}  # pistonflags hands every piston the global reward
# EPyMARL's env config, written into its config/envs/ (Sacred refuses env_args keys that no config
# file declares); gymma passes the keys past its own to gym.make
PEER_ENV_CONFIG = "pistonflags_bench"
PEER_ENV = {"env": "gymma", "env_args": {"key": ENV_ID, "time_limit": MAX_CYCLES, "pretrained_wrapper": None,
                                         "n_pistons": N_PISTONS, "max_cycles": MAX_CYCLES,
                                         "time_penalty": TIME_PENALTY}}

# module-level `import smaclite` (through smaclite_wrapper) made optional
SMACLITE_IMPORT = "from .smaclite_wrapper import SMACliteWrapper\n"
SMACLITE_OPTIONAL = ("try:  # smaclite is not installed for this benchmark\n"
                     "    from .smaclite_wrapper import SMACliteWrapper\n"
                     "except ImportError:\n"
                     "    SMACliteWrapper = None\n")

LAUNCHER = '''\
"""Runs a framework's main.py in this process with timers on its runner's episodes and its learner.

    BENCH_SPEC=spec.json python bench_launcher.py path/to/main.py ARGS...
"""
import atexit, importlib, json, os, runpy, sys, time

import torch

torch.set_num_threads(1)
with open(os.environ["BENCH_SPEC"]) as f:
    SPEC = json.load(f)
main = os.path.abspath(sys.argv[1])
sys.argv = [main] + sys.argv[2:]
sys.path.insert(0, os.path.dirname(main))
T = {"first": None, "last": None, "train_episode_s": 0.0, "train_episodes": 0, "train_steps": 0,
     "test_s": 0.0, "test_episodes": 0, "update_s": 0.0, "updates": 0, "update_each_s": []}


def mark(t0, t1):
    if T["first"] is None:
        T["first"] = t0
    T["last"] = t1


def wrap(path, make):
    module, _, attr = path.partition(":")
    owner = importlib.import_module(module)
    *owners, name = attr.split(".")
    for o in owners:
        owner = getattr(owner, o)
    setattr(owner, name, make(getattr(owner, name)))


def timed_run(f):
    def run(self, *a, **k):
        test = bool(k.get("test_mode", a[0] if a else False))
        t_env, t0 = self.t_env, time.perf_counter()
        out = f(self, *a, **k)
        t1 = time.perf_counter()
        mark(t0, t1)
        dt = t1 - t0
        if test:
            T["test_s"] += dt
            T["test_episodes"] += 1
        else:
            T["train_episode_s"] += dt
            T["train_episodes"] += 1
            T["train_steps"] += self.t_env - t_env
        return out
    return run


def timed_train(f):
    def train(self, *a, **k):
        t0 = time.perf_counter()
        out = f(self, *a, **k)
        t1 = time.perf_counter()
        mark(t0, t1)
        T["update_s"] += t1 - t0
        T["update_each_s"].append(t1 - t0)
        T["updates"] += 1
        return out
    return train


wrap(SPEC["runner"], timed_run)
wrap(SPEC["learner"], timed_train)


@atexit.register
def dump():
    T["span_s"] = T["last"] - T["first"] if T["first"] is not None else 0.0
    T["torch_threads"] = torch.get_num_threads()
    T["torch"] = torch.__version__
    with open(SPEC["out"], "w") as f:
        json.dump(T, f)


runpy.run_path(main, run_name="__main__")
'''

DECO_HOOKS = {"runner": "decomarl.runners.episode_runner:EpisodeRunner.run",
              "learner": "decomarl.learners.q_learner:QLearner.train"}
PEER_HOOKS = {"runner": "runners.episode_runner:EpisodeRunner.run", "learner": "learners.q_learner:QLearner.train"}


def fail(msg: str) -> NoReturn:
    sys.exit(f"vs_epymarl: {msg}")


def sh(cmd: list[str], **kw: Any) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=True, text=True, check=False, **kw)
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or [""]
        fail(f"{shlex.join(cmd)} failed ({r.returncode}): {tail[0]}")
    return r


def peer_checkout(peer_src: str | None, workdir: str) -> tuple[str, str]:
    """-> (EPyMARL tree, what is known of its commit); clones the pinned commit when not given one."""
    if peer_src is None:
        peer_src = os.path.join(workdir, "repo")
        if not os.path.isdir(os.path.join(peer_src, ".git")):
            print(f"cloning {PEER_URL} into {peer_src}", flush=True)
            sh(["git", "clone", "--quiet", PEER_URL, peer_src])
        head = sh(["git", "-C", peer_src, "rev-parse", "HEAD"]).stdout.strip()
        if head != PEER_COMMIT:
            sh(["git", "-C", peer_src, "checkout", "--quiet", PEER_COMMIT])
    if not os.path.isfile(os.path.join(peer_src, "src", "main.py")):
        fail(f"{peer_src}: no src/main.py, not an EPyMARL tree")
    if not os.path.isdir(os.path.join(peer_src, ".git")):
        return peer_src, f"{PEER_COMMIT[:7]} assumed ({peer_src} is not a git checkout)"
    head = sh(["git", "-C", peer_src, "rev-parse", "HEAD"]).stdout.strip()
    return peer_src, head if head == PEER_COMMIT else f"{head} (NOT the pinned {PEER_COMMIT})"


def patch_text(path: str, old: str, new: str) -> None:
    with open(path) as f:
        text = f.read()
    if text.count(old) != 1:
        fail(f"{path}: expected {old.strip()!r} once; is this EPyMARL {PEER_COMMIT[:7]}?")
    with open(path, "w") as f:
        f.write(text.replace(old, new))


def prepare_peer_tree(peer_src: str, workdir: str, pistonflags: str) -> str:
    """A patched copy of EPyMARL's src/ under workdir/peer (results land in workdir/peer/results)
    with the env config PEER_ENV, and pistonflags.py in workdir/envmods (put on PYTHONPATH).
    -> the copy's main.py."""
    dst = os.path.join(workdir, "peer", "src")
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(os.path.join(peer_src, "src"), dst)
    patch_text(os.path.join(dst, "envs", "__init__.py"), SMACLITE_IMPORT, SMACLITE_OPTIONAL)
    with open(os.path.join(dst, "config", "envs", f"{PEER_ENV_CONFIG}.yaml"), "w") as f:
        yaml.safe_dump(PEER_ENV, f, sort_keys=False)
    os.makedirs(os.path.join(workdir, "envmods"), exist_ok=True)
    shutil.copy(pistonflags, os.path.join(workdir, "envmods", "pistonflags.py"))
    return os.path.join(dst, "main.py")


def peer_requirements() -> list[str]:
    """Our venv's versions of the packages the peer needs (read from this interpreter's metadata)."""
    reqs = []
    for name in PEER_MIRRORED:
        try:
            v = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            fail(f"{name} is not installed in {sys.prefix}; run this script with the project's venv")
        reqs.append(f"{name}[butterfly]=={v}" if name == "pettingzoo" else f"{name}=={v}")
    return reqs


def peer_venv(workdir: str) -> str:
    """workdir/venv, made (or remade when its requirements changed) -> its python."""
    venv = os.path.join(workdir, "venv")
    py, marker = os.path.join(venv, "bin", "python"), os.path.join(venv, "bench-requirements.txt")
    reqs = peer_requirements()
    want = "\n".join(PEER_TORCH + reqs) + "\n"
    if os.path.exists(py) and os.path.exists(marker):
        with open(marker) as f:
            if f.read() == want:
                return py
    print(f"making the EPyMARL venv {venv} (once)", flush=True)
    shutil.rmtree(venv, ignore_errors=True)
    sh([sys.executable, "-m", "venv", venv])
    pip = [py, "-m", "pip", "install", "--quiet"]
    sh(pip + PEER_TORCH)
    sh(pip + reqs)
    with open(marker, "w") as f:
        f.write(want)
    return py


def with_args(pairs: dict[str, Any]) -> list[str]:
    """Sacred `with` updates: values as Python literals (Sacred reads them with ast.literal_eval),
    strings bare (what does not parse stays a string; EPyMARL names its results folder after the
    bare text of env_args.key)."""
    return [f"{k}={v}" if isinstance(v, str) else f"{k}={v!r}" for k, v in pairs.items()]


def side_settings(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any]]:
    common = {"t_max": args.t_max, "seed": args.seed, "batch_size": args.batch_size,
              "buffer_size": args.buffer_size, "log_interval": args.log_interval}
    deco = {**common, **{d: v for _, d, _, v in SHARED if d}, **DECO_ONLY}
    peer = {**common, **{p: v for _, _, p, v in SHARED if p}, **PEER_ONLY,
            "runner_log_interval": args.log_interval, "learner_log_interval": args.log_interval}
    return deco, peer


def run_side(name: str, py: str, main: str, argv: list[str], hooks: dict[str, str], env: dict[str, str],
             workdir: str, tag: str) -> dict[str, Any]:
    """One run in its own process under the launcher -> its timings."""
    logs = os.path.join(workdir, "logs")
    os.makedirs(logs, exist_ok=True)
    out, spec = os.path.join(logs, f"{tag}.timings.json"), os.path.join(logs, f"{tag}.spec.json")
    if os.path.exists(out):
        os.remove(out)
    with open(spec, "w") as f:
        json.dump({**hooks, "out": out}, f)
    cmd = [py, os.path.join(workdir, "bench_launcher.py"), main, *argv]
    full_env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "BENCH_SPEC": spec, **env}
    log = os.path.join(logs, f"{tag}.log")
    with open(log, "w") as f:
        rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=full_env, cwd=workdir, check=False).returncode
    if rc != 0 or not os.path.exists(out):
        with open(log) as f:
            print("\n".join(f.read().strip().splitlines()[-15:]), file=sys.stderr)
        fail(f"{name} run failed (exit {rc}); log {log}")
    with open(out) as f:
        t = json.load(f)
    if t["torch_threads"] != 1:
        print(f"warning: {name} ran with {t['torch_threads']} torch threads", file=sys.stderr)
    return t


def sacred_wall(run_dir: str | None) -> float | None:
    """start -> stop of a Sacred run.json, seconds (None when not found)."""
    try:
        with open(os.path.join(run_dir or "", "run.json")) as f:
            r = json.load(f)
        start, stop = (datetime.datetime.fromisoformat(r[k]) for k in ("start_time", "stop_time"))
        return (stop - start).total_seconds()
    except (OSError, KeyError, TypeError, ValueError):
        return None


def read_text(path: str) -> str | None:
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return f.read().strip()


def newest_run_dir(root: str) -> str | None:
    ids = [int(d) for d in os.listdir(root) if d.isdigit()] if os.path.isdir(root) else []
    return os.path.join(root, str(max(ids))) if ids else None


def rates(t: dict[str, Any]) -> dict[str, float]:
    span = t["span_s"] - t["test_s"]
    return {"steps_s": t["train_steps"] / span if span > 0 else float("nan"),
            "collect_s": t["train_steps"] / t["train_episode_s"] if t["train_episode_s"] > 0 else float("nan"),
            "ms_update": 1e3 * t["update_s"] / t["updates"] if t["updates"] else float("nan"),
            "ms_update_median": 1e3 * statistics.median(t["update_each_s"]) if t["updates"] else float("nan"),
            "updates": float(t["updates"]), "steps": float(t["train_steps"])}


def machine() -> str:
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), model)
    except OSError:
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"{model}; {os.cpu_count()} logical cores ({usable} usable); {platform.platform()}; "
            f"Python {platform.python_version()}; load average {os.getloadavg()[0]:.2f}")


def fmt(x: float, ratio: bool = False) -> str:
    if math.isnan(x):
        return "n/a"
    if not ratio and float(x).is_integer():
        return str(int(x))
    return f"{x:.2f}" if ratio or x < 100 else f"{x:.0f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--peer-src", default=None, help="an EPyMARL tree (else cloned at the pinned commit)")
    p.add_argument("--workdir", default="/tmp/decomarl_bench/epymarl", help="clone, venv, logs and results")
    p.add_argument("--pistonflags", default=os.path.join(REPO, "..", "shared", "anchors", "pistonflags.py"))
    p.add_argument("--t-max", type=int, default=20000, help="training env steps per run")
    p.add_argument("--rounds", type=int, default=2, help="EPyMARL-then-DecoMARL pairs")
    p.add_argument("--batch-size", type=int, default=32, help="episodes per update")
    p.add_argument("--buffer-size", type=int, default=5000, help="episodes kept")
    p.add_argument("--log-interval", type=int, default=5000, help="env steps between log lines")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    workdir = os.path.abspath(args.workdir)
    pistonflags = os.path.abspath(args.pistonflags)
    if not os.path.isfile(pistonflags):
        fail(f"--pistonflags {pistonflags}: no such file")
    os.makedirs(workdir, exist_ok=True)

    peer_src, peer_commit = peer_checkout(args.peer_src, workdir)
    peer_main = prepare_peer_tree(peer_src, workdir, pistonflags)
    peer_py = peer_venv(workdir)
    with open(os.path.join(workdir, "bench_launcher.py"), "w") as f:
        f.write(LAUNCHER)

    deco, peer = side_settings(args)
    deco_results = os.path.join(workdir, "decomarl_results")
    deco_main = os.path.join(REPO, "src", "main.py")
    deco_argv = ["--config=qmix", "--env-config=pistonball", "with", *with_args(deco),
                 f"local_results_path={deco_results}"]
    peer_argv = ["--config=qmix", f"--env-config={PEER_ENV_CONFIG}", "with", *with_args(peer)]
    peer_env = {"PYTHONPATH": os.path.join(workdir, "envmods")}
    peer_sacred = os.path.join(workdir, "peer", "results", "sacred", "qmix", ENV_ID)
    launcher = os.path.join(workdir, "bench_launcher.py")

    print(f"machine: {machine()}")
    print(f"command: {shlex.join([sys.executable, *sys.argv])}")
    print(f"EPyMARL: {PEER_URL} at {peer_commit}; tree {peer_src}; patched copy {os.path.dirname(peer_main)}")
    print(f"EPyMARL run: OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH={peer_env['PYTHONPATH']} "
          f"{shlex.join([peer_py, launcher, peer_main, *peer_argv])}")
    print(f"DecoMARL run: OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 "
          f"{shlex.join([sys.executable, launcher, deco_main, *deco_argv])}")
    print("both: QMIX, 15 pistons, 4 flags per piston, 3 actions, " + ", ".join(
        f"{what} {v}" for what, _, _, v in SHARED) + f"; batch {args.batch_size}, buffer {args.buffer_size}, "
        f"t_max {args.t_max}, seed {args.seed}, 1 torch thread", flush=True)

    runs: dict[str, list[dict[str, Any]]] = {"EPyMARL": [], "DecoMARL": []}
    print("\n| round | side | env steps | env steps/s | collect steps/s | ms/update | updates "
          "| test episodes (s) | timed span s | Sacred start->stop s |\n|---|---|---|---|---|---|---|---|---|---|")
    for r in range(args.rounds):
        t = run_side("EPyMARL", peer_py, peer_main, peer_argv, PEER_HOOKS, peer_env, workdir, f"epymarl_r{r}")
        t["sacred_s"] = sacred_wall(newest_run_dir(peer_sacred))
        runs["EPyMARL"].append(t)
        rundir_file = os.path.join(workdir, "logs", f"decomarl_r{r}.rundir")
        if os.path.exists(rundir_file):
            os.remove(rundir_file)
        t = run_side("DecoMARL", sys.executable, deco_main, deco_argv, DECO_HOOKS,
                     {"DECOMARL_RUN_DIR_FILE": rundir_file}, workdir, f"decomarl_r{r}")
        t["sacred_s"] = sacred_wall(read_text(rundir_file))
        runs["DecoMARL"].append(t)
        for side in runs:
            t, m = runs[side][-1], rates(runs[side][-1])
            sac = "n/a" if t["sacred_s"] is None else f"{t['sacred_s']:.1f}"
            print(f"| {r} | {side} | {t['train_steps']} | {fmt(m['steps_s'])} | {fmt(m['collect_s'])} "
                  f"| {fmt(m['ms_update'])} | {t['updates']} | {t['test_episodes']} ({t['test_s']:.1f}) "
                  f"| {t['span_s']:.1f} | {sac} |",
                  flush=True)

    med = {side: {k: statistics.median(rates(t)[k] for t in ts) for k in rates(ts[0])} for side, ts in runs.items()}
    rows = [("env steps/s (training loop, tests excluded)", "steps_s"),
            ("collect steps/s (runner)", "collect_s"),
            ("ms per update (QLearner.train, mean)", "ms_update"),
            ("ms per update (QLearner.train, median)", "ms_update_median"),
            ("updates", "updates"),
            ("training env steps", "steps")]
    print(f"\nmedians over {args.rounds} round(s); load average now {os.getloadavg()[0]:.2f}\n")
    print("| | EPyMARL | DecoMARL | DecoMARL / EPyMARL |\n|---|---|---|---|")
    for label, k in rows:
        e, d = med["EPyMARL"][k], med["DecoMARL"][k]
        ratio = d / e if e and not (math.isnan(e) or math.isnan(d)) else float("nan")
        print(f"| {label} | {fmt(e)} | {fmt(d)} | {fmt(ratio, ratio=True)} |")
    print("\nratios: above 1 is faster for DecoMARL in the steps/s rows, below 1 in ms per update")
    if not all(t["updates"] for ts in runs.values() for t in ts):
        print(f"a run did no update: the first needs {args.batch_size} episodes in the buffer; raise --t-max")


if __name__ == "__main__":
    main()
