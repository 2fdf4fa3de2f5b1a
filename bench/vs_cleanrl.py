"""DecoMARL's TD3 beside CleanRL's ``cleanrl/td3_continuous_action.py`` on Gymnasium's Swimmer-v5.

Both run the same TD3: one env, 256-256 actor and twin critics, batch 256, lr 3e-4, buffer 1e6,
τ 0.005, exploration noise 0.1, target noise 0.2 clipped at 0.5, the actor and targets every
second critic update, ``L - 1`` uniform random steps first and ``T - L`` updates in all
(T = ``--t-max``, L = ``--learning-starts``), 1 torch thread, no checkpoints, TensorBoard logs on
(CleanRL's every 100 steps, DecoMARL's once per log window). Not matched: DecoMARL's TD3 clips
gradient norms at 0.5, CleanRL's does not clip. Each round runs
CleanRL then DecoMARL, each in its own process; every run is timed over its training loop alone:

* CleanRL: from its ``start_time`` (after imports, env and networks) to the end of its step loop.
* DecoMARL (``src/main.py --config=td3 --env-config=swimmer``, MaMuJoCo Swimmer 2x1 seen as one
  agent): from the end of the test episode that ``Trainer.train`` always runs first to the last
  log line before the final test (Sacred's metric timestamps in ``metrics.json``), so neither
  test episode (one each, ``test_nepisode=1``) is in its loop time.

Setup (process launch to loop start; DecoMARL's includes its first test episode) and the time
after the loop are printed apart. DecoMARL collects whole 1,000-step episodes before their
updates, so T and L must be multiples of 1,000. Its losses are ``torch.compile`` graphs by
default (``--compile false`` turns that off); the compile time falls inside its loop.

CleanRL is pinned at ``PINNED_COMMIT``: ``--peer-src`` names a checkout of it, else it is cloned
into ``--workdir``. Its script gets the Gymnasium 1.x fixes and one timing line (``PATCHES``) and
runs in its own venv (``<workdir>/cleanrl/venv``, made once) with the torch, Gymnasium, MuJoCo,
NumPy, imageio and TensorBoard versions of this interpreter's environment, plus tyro.

    python bench/vs_cleanrl.py [--t-max 30000] [--learning-starts 5000] [--rounds 2] [--seed 1]
                               [--compile true|false] [--workdir /tmp/decomarl_bench] [--peer-src DIR]
"""
from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PEER_URL = "https://github.com/vwxyzjn/cleanrl"
PINNED_COMMIT = "fe8d8a03c41a7ef5b523e2e354bd01c363e786bb"  # 2026-04-20, "docs: fix PPO title, ..."
PEER_SCRIPT = "cleanrl/td3_continuous_action.py"
EPISODE = 1000  # Swimmer-v5's time limit

# (what it fixes, text in the pinned script, its replacement): each must match exactly once.
PATCHES: list[tuple[str, str, str]] = [
    ("same-step autoreset (Gymnasium 1.x vector envs reset on the next step by default)",
     "for i in range(args.num_envs)]\n    )",
     "for i in range(args.num_envs)],\n        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,\n    )"),
    ("final observation key: final_obs (Gymnasium 1.x) instead of final_observation",
     'infos["final_observation"][idx]',
     'infos["final_obs"][idx]'),
    ("final_info: a dict of arrays masked by _final_info (Gymnasium 1.x), not a list of dicts",
     '            for info in infos["final_info"]:\n'
     '                if info is not None:\n'
     '                    print(f"global_step={global_step}, episodic_return={info[\'episode\'][\'r\']}")\n'
     '                    writer.add_scalar("charts/episodic_return", info["episode"]["r"], global_step)\n'
     '                    writer.add_scalar("charts/episodic_length", info["episode"]["l"], global_step)\n'
     '                    break\n',
     '            for idx in np.flatnonzero(infos["_final_info"]):\n'
     '                ep = infos["final_info"]["episode"]\n'
     '                print(f"global_step={global_step}, episodic_return={ep[\'r\'][idx]}")\n'
     '                writer.add_scalar("charts/episodic_return", ep["r"][idx], global_step)\n'
     '                writer.add_scalar("charts/episodic_length", ep["l"][idx], global_step)\n'
     '                break\n'),
    ("timing: the end of the training loop",
     "\n    if args.save_model:\n        model_path",
     "\n    loop_end_time = time.time()  # bench: end of the training loop\n"
     "    if args.save_model:\n        model_path"),
]

# Runs the patched script in-process with 1 torch thread and writes what the bench reads.
RUNNER = '''"""Run a patched CleanRL script (argv: result.json, source dir, script, its args...)."""
import json, runpy, sys
import torch
torch.set_num_threads(1)
out, src, script = sys.argv[1:4]
sys.argv = [script] + sys.argv[4:]
sys.path.insert(0, src)
g = runpy.run_path(script, run_name="__main__")


def steps(opt):
    return int(max((float(s["step"]) for s in opt.state.values()), default=0))


with open(out, "w") as f:
    json.dump({"loop_start": g["start_time"], "loop_end": g["loop_end_time"], "env_steps": g["global_step"] + 1,
               "updates": steps(g["q_optimizer"]), "actor_updates": steps(g["actor_optimizer"]),
               "threads": torch.get_num_threads()}, f)
'''


@dataclass
class Run:
    name: str
    env_steps: int
    updates: int
    loop_s: float
    setup_s: float
    after_s: float

    @property
    def steps_per_s(self) -> float:
        return self.env_steps / self.loop_s

    @property
    def process_s(self) -> float:
        return self.setup_s + self.loop_s + self.after_s


def fail(msg: str) -> SystemExit:
    return SystemExit(f"vs_cleanrl: error: {msg}")


# --- CleanRL: source, patch, venv -------------------------------------------------------------
def peer_source(peer_src: str | None, workdir: Path) -> Path:
    """The CleanRL checkout: ``peer_src`` as given, else a clone at ``PINNED_COMMIT``."""
    if peer_src:
        src = Path(peer_src).resolve()
    else:
        src = workdir / "cleanrl" / "src"
        if not (src / ".git").is_dir():
            src.parent.mkdir(parents=True, exist_ok=True)
            subprocess.run(["git", "clone", "--quiet", PEER_URL, str(src)], check=True)
        if git_commit(src) != PINNED_COMMIT:
            subprocess.run(["git", "-C", str(src), "checkout", "--quiet", PINNED_COMMIT], check=True)
    if not (src / PEER_SCRIPT).is_file() or not (src / "cleanrl_utils" / "buffers.py").is_file():
        raise fail(f"{src}: not a CleanRL checkout (no {PEER_SCRIPT} or cleanrl_utils/buffers.py)")
    return src


def git_commit(src: Path) -> str | None:
    r = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 and (src / ".git").exists() else None


def patch_script(src: Path, dest: Path) -> Path:
    """``PEER_SCRIPT`` with ``PATCHES`` applied, written to ``dest``; each must match once."""
    text = (src / PEER_SCRIPT).read_text()
    for what, old, new in PATCHES:
        n = text.count(old)
        if n != 1:
            raise fail(f"{src / PEER_SCRIPT}: patch '{what}' matched {n} times, not once: "
                       f"the file differs from commit {PINNED_COMMIT[:12]}")
        text = text.replace(old, new)
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(text)
    return dest


def peer_requirements() -> list[str]:
    """What the CleanRL script imports (Gymnasium's MuJoCo envs import imageio), at this
    environment's versions where it has them."""
    def v(name: str) -> str:
        return importlib.metadata.version(name).split("+")[0]
    return [f"torch=={v('torch')}", "setuptools<82", f"numpy=={v('numpy')}", f"gymnasium=={v('gymnasium')}",
            f"mujoco=={v('mujoco')}", f"imageio=={v('imageio')}", f"tensorboard=={v('tensorboard')}", "tyro"]


def peer_venv(venv: Path) -> Path:
    """The venv's python; made and filled once, reused while its requirements stay the same."""
    reqs = peer_requirements()
    stamp, python = venv / "bench_requirements.txt", venv / "bin" / "python"
    if python.exists() and stamp.exists() and stamp.read_text().split("\n") == reqs:
        return python
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(python), "-m", "pip", "install", "-qq"]
    subprocess.run([*pip, reqs[0], reqs[1]], check=True)  # torch first: the pinned (CPU) build
    subprocess.run([*pip, *reqs], check=True)
    stamp.write_text("\n".join(reqs))
    return python


# --- the two runs --------------------------------------------------------------------------
def child_env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def launch(name: str, cmd: list[str], cwd: Path, log: Path, env: dict[str, str]) -> tuple[float, float]:
    """Run ``cmd`` with its output in ``log``; -> (launch, exit) epoch seconds."""
    cwd.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    with open(log, "w") as f:
        rc = subprocess.run(cmd, cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT).returncode
    t1 = time.time()
    if rc != 0:
        tail = log.read_text().strip().splitlines()[-1:] or ["(no output)"]
        raise fail(f"{name} run exited {rc}: {tail[0]} (full output: {log})")
    return t0, t1


def cleanrl_cmd(python: Path, runner: Path, script: Path, src: Path, out: Path, a: argparse.Namespace) -> list[str]:
    return [str(python), str(runner), str(out), str(src), str(script), "--env-id", "Swimmer-v5",
            "--seed", str(a.seed), "--total-timesteps", str(a.t_max), "--learning-starts", str(a.learning_starts - 1),
            "--batch-size", "256", "--buffer-size", "1000000", "--learning-rate", "0.0003", "--tau", "0.005",
            "--policy-noise", "0.2", "--noise-clip", "0.5", "--exploration-noise", "0.1",
            "--policy-frequency", "2", "--gamma", "0.99", "--no-cuda"]


def run_cleanrl(cmd: list[str], rundir: Path, out: Path) -> Run:
    t0, t1 = launch("CleanRL", cmd, rundir, rundir / "stdout.txt", child_env())
    r = json.loads(out.read_text())
    if r["threads"] != 1:
        raise fail(f"CleanRL ran with {r['threads']} torch threads, not 1")
    return Run("CleanRL", int(r["env_steps"]), int(r["updates"]), r["loop_end"] - r["loop_start"],
               r["loop_start"] - t0, t1 - r["loop_end"])


def decomarl_cmd(a: argparse.Namespace, results: Path) -> list[str]:
    t, ls = a.t_max, a.learning_starts
    updates = {
        "env_args.scenario": "Swimmer", "env_args.agent_conf": "2x1", "seed": a.seed, "t_max": t,
        "batch_size_run": 1, "batch_size": 256, "buffer_size": 1000000,
        "start_steps": ls - 1, "learning_starts": ls + 1,  # the update count of CleanRL's `global_step > L - 1`
        "actor_hidden_dim": 256, "critic_hidden_dim": 256, "actor_lr": 0.0003, "critic_lr": 0.0003,
        "gamma": 0.99, "target_tau": 0.005, "policy_delay": 2, "policy_delay_first": False,
        "sigma_start": 0.1, "sigma_finish": 0.1, "target_sigma_start": 0.2, "target_sigma_finish": 0.2,
        "target_noise_clip": 0.5, "compile": a.compile == "true", "torch_threads": 1,
        "test_nepisode": 1, "test_interval": t + 1, "log_interval": t,
        "save_model": False, "use_tqdm": False, "use_tensorboard": True, "local_results_path": str(results)}
    return [sys.executable, "src/main.py", "--config=td3", "--env-config=swimmer", "with",
            *(f"{k}={v}" for k, v in updates.items())]


def run_decomarl(cmd: list[str], rundir: Path) -> Run:
    rundir.mkdir(parents=True, exist_ok=True)
    where = rundir / "run_dir.txt"  # main.py writes its Sacred run dir there
    t0, t1 = launch("DecoMARL", cmd, REPO, rundir / "stdout.txt", {**child_env(), "DECOMARL_RUN_DIR_FILE": str(where)})
    run_dir = Path(where.read_text().strip())
    metrics = json.loads((run_dir / "metrics.json").read_text())
    result = json.loads((run_dir / "run.json").read_text())["result"]
    t_env, window = int(result["t_env"]), metrics["env_steps_per_s"]
    if window["steps"] != [t_env] or metrics["test_return_mean"]["steps"][0] != 0:
        raise fail(f"{run_dir}/metrics.json: expected one log window ending at t_env {t_env} after a test at 0")
    start = utc_epoch(metrics["test_return_mean"]["timestamps"][0])
    end = utc_epoch(window["timestamps"][0])
    updates = round(metrics["update_to_data"]["values"][0] * t_env)  # the one window spans all t_env steps
    return Run("DecoMARL", t_env, updates, end - start, start - t0, t1 - end)


def utc_epoch(stamp: str) -> float:
    """Sacred's metric timestamp (naive UTC, ISO format) as epoch seconds."""
    return datetime.fromisoformat(stamp).replace(tzinfo=timezone.utc).timestamp()


# --- report ------------------------------------------------------------------------------------
def machine() -> str:
    model = "unknown CPU"
    try:
        model = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    load = " / ".join(f"{x:.2f}" for x in os.getloadavg())
    return f"{model}, {os.cpu_count()} cores (load average {load} at the start)"


def run_table(runs: list[tuple[int, Run]]) -> str:
    rows = ["| round | framework | env steps | updates | loop s | env steps/s | setup s | after loop s | process s |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for i, r in runs:
        rows.append(f"| {i} | {r.name} | {r.env_steps} | {r.updates} | {r.loop_s:.1f} | {r.steps_per_s:.1f} "
                    f"| {r.setup_s:.1f} | {r.after_s:.1f} | {r.process_s:.1f} |")
    return "\n".join(rows)


def summary_table(peer: list[Run], ours: list[Run]) -> str:
    def med(runs: list[Run], key: str) -> float:
        return statistics.median(getattr(r, key) for r in runs)
    rows = ["| median | CleanRL | DecoMARL | DecoMARL / CleanRL |", "|---|---:|---:|---:|"]
    for label, key, fmt in (("env steps/s (loop)", "steps_per_s", ".1f"), ("updates", "updates", ".0f"),
                            ("loop s", "loop_s", ".1f"), ("setup s", "setup_s", ".1f"),
                            ("process s", "process_s", ".1f")):
        p, o = med(peer, key), med(ours, key)
        rows.append(f"| {label} | {p:{fmt}} | {o:{fmt}} | {o / p:.2f} |" if p else f"| {label} | {p} | {o} | - |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--t-max", type=int, default=30000, help="env steps of each run (a multiple of 1000)")
    ap.add_argument("--learning-starts", type=int, default=5000,
                    help="L: L - 1 random steps, then T - L updates on both sides (a multiple of 1000)")
    ap.add_argument("--rounds", type=int, default=2, help="rounds of CleanRL then DecoMARL")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--compile", choices=("true", "false"), default="true", help="DecoMARL's torch.compile losses")
    ap.add_argument("--workdir", default="/tmp/decomarl_bench", help="CleanRL's clone and venv, and the run dirs")
    ap.add_argument("--peer-src", default=None, help="an existing CleanRL checkout (else cloned at the pinned commit)")
    a = ap.parse_args()
    for flag, v in (("--t-max", a.t_max), ("--learning-starts", a.learning_starts)):
        if v <= 0 or v % EPISODE:
            raise fail(f"{flag} {v}: must be a positive multiple of {EPISODE} (DecoMARL collects whole episodes)")
    if a.learning_starts >= a.t_max:
        raise fail(f"--learning-starts {a.learning_starts}: must be below --t-max {a.t_max}")

    workdir = Path(a.workdir).resolve()
    src = peer_source(a.peer_src, workdir)
    script = patch_script(src, workdir / "cleanrl" / "patched" / Path(PEER_SCRIPT).name)
    runner = workdir / "cleanrl" / "run_patched.py"
    runner.write_text(RUNNER)
    python = peer_venv(workdir / "cleanrl" / "venv")
    runs_root = workdir / "runs" / time.strftime("%Y%m%d-%H%M%S")

    digest = hashlib.sha256((src / PEER_SCRIPT).read_bytes()).hexdigest()[:12]
    print(f"machine: {machine()}")
    print(f"command: {' '.join([Path(sys.executable).name, *sys.argv])}")
    print(f"CleanRL: {src} (commit {git_commit(src) or 'unknown: not a git checkout'}; pinned {PINNED_COMMIT}; "
          f"{PEER_SCRIPT} sha256 {digest}), patched: {'; '.join(p[0] for p in PATCHES)}")
    print(f"DecoMARL compile={a.compile}; run dirs under {runs_root}")
    runs: list[tuple[int, Run]] = []
    for i in range(1, a.rounds + 1):
        rd = runs_root / f"round{i}"
        out = rd / "cleanrl" / "result.json"
        c = cleanrl_cmd(python, runner, script, src, out, a)
        d = decomarl_cmd(a, rd / "decomarl" / "results")
        if i == 1:
            print(f"CleanRL command (cwd {rd / 'cleanrl'}): {' '.join(c)}")
            print(f"DecoMARL command (cwd {REPO}): {' '.join(d)}")
        for side in ("CleanRL", "DecoMARL"):
            r = run_cleanrl(c, rd / "cleanrl", out) if side == "CleanRL" else run_decomarl(d, rd / "decomarl")
            runs.append((i, r))
            print(f"round {i} {r.name}: {r.env_steps} env steps, {r.updates} updates, loop {r.loop_s:.1f} s "
                  f"({r.steps_per_s:.1f} env steps/s), setup {r.setup_s:.1f} s, after loop {r.after_s:.1f} s",
                  flush=True)
    print()
    print(run_table(runs))
    print()
    print(summary_table([r for _, r in runs if r.name == "CleanRL"], [r for _, r in runs if r.name == "DecoMARL"]))


if __name__ == "__main__":
    main()
