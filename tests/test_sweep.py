"""decomarl.studies.sweep and decomarl.studies.experiment with the local backend: grid × seeds expansion, bad
input before any run, a failing run listed with the one command that re-runs exactly it, a
recipe whose second step starts from the first step's run dirs, the shipped recipes, and a sweep
stopped by Ctrl-C or SIGTERM."""
from __future__ import annotations

import glob
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import ROOT, read_run, sacred_run_dirs
from decomarl.studies.sweep import SweepError, expand, parse_grid
from decomarl.studies.sweep import main as sweep_main
from decomarl.studies.sweep.recipe import load_recipe
from decomarl.studies.sweep.slurm import parse_time

TINY = ["env_args.n_pistons=3", "batch_size=2", "test_nepisode=2", "test_interval=300", "log_interval=300",
        "use_tensorboard=False"]


def _config(run_dir: str) -> dict:
    return json.loads(Path(run_dir, "config.json").read_text())


def _module(tool: str, args: list[str], cwd) -> subprocess.CompletedProcess:
    """``python -m decomarl <tool> *args``."""
    return subprocess.run([sys.executable, "-m", *tool.split(), *args], cwd=str(cwd), capture_output=True, text=True,
                          check=False, timeout=600)


# --------------------------------------------------------------------------------- no runs
def test_grid_times_seeds_is_the_cartesian_product_in_a_stable_order():
    grid = parse_grid(["actor_update=individual,joint", "actor_groups=[[0],[1,2]],shared", "lr=1e-3"])
    runs = expand("jad3", "pistonball_continuous", ["t_max=500"], grid, [3, 1])
    assert len(runs) == 2 * 2 * 1 * 2
    assert [r.id for r in runs] == [str(i) for i in range(1, 9)]
    assert [(r.point, r.seeds) for r in runs[:3]] == [
        (("actor_update=individual", "actor_groups=[[0],[1,2]]", "lr=1e-3"), (3,)),
        (("actor_update=individual", "actor_groups=[[0],[1,2]]", "lr=1e-3"), (1,)),
        (("actor_update=individual", "actor_groups=shared", "lr=1e-3"), (3,))]
    assert runs[-1].point == ("actor_update=joint", "actor_groups=shared", "lr=1e-3") and runs[-1].seeds == (1,)
    assert runs[0].argv() == ["--config=jad3", "--env-config=pistonball_continuous", "with", "seed=3",
                              "use_tqdm=False", "t_max=500", "actor_update=individual", "actor_groups=[[0],[1,2]]",
                              "lr=1e-3"]
    assert runs[0].argv(resume=["/r/7"])[-1] == "resume=/r/7"
    assert len({r.point for r in runs}) == 4 and {r.seeds for r in runs} == {(1,), (3,)}


def test_seeds_per_job_packs_each_grid_points_seeds_into_runs_of_k():
    runs = expand("jad3", "pistonball_continuous", ["t_max=500"], parse_grid(["lr=1e-3,5e-4"]), [1, 2, 3, 4, 5],
                  seeds_per_job=2)
    assert [(r.id, r.point, r.seeds) for r in runs] == [
        ("1", ("lr=1e-3",), (1, 2)), ("2", ("lr=1e-3",), (3, 4)), ("3", ("lr=1e-3",), (5,)),
        ("4", ("lr=5e-4",), (1, 2)), ("5", ("lr=5e-4",), (3, 4)), ("6", ("lr=5e-4",), (5,))]
    assert runs[0].argv()[3:6] == ["seeds=[1,2]", "use_tqdm=False", "t_max=500"]
    assert runs[2].argv()[3] == "seed=5"
    assert runs[0].argv(resume=["/r/1", "/r/2"])[3:] == ["use_tqdm=False", "t_max=500", "lr=1e-3", "resume=[/r/1,/r/2]"]
    assert runs[0].argv(seeds=(2,))[3] == "seed=2"
    assert runs[0].describe() == "[1] jad3 on pistonball_continuous, seeds 1 2, lr=1e-3"


@pytest.mark.parametrize("grid, updates, seeds, needle", [
    (["lr"], [], [1], "--grid lr: expected key=value1,value2"),
    (["lr=1e-3,,5e-4"], [], [1], "--grid lr=1e-3,,5e-4: an empty value"),
    (["lr=1", "lr=2"], [], [1], "--grid lr: given twice"),
    (["lr=1,2"], ["lr=3"], [1], "lr: set both in 'with' and in --grid"),
    ([], ["seed=3"], [1], "use --seeds"),
    ([], ["seeds=[3,4]"], [1], "use --seeds"),
    (["seeds=[1],[2]"], [], [1], "--grid seeds=...: use --seeds"),
    ([], [], [1, 1], "a seed is given twice"),
])
def test_bad_grids_and_overrides_name_the_problem(grid, updates, seeds, needle):
    with pytest.raises(SweepError, match=needle.replace("[", r"\[")):
        expand("qmix", "pistonball", updates, parse_grid(grid), seeds)


@pytest.mark.parametrize("text, minutes", [("1", 1), ("90", 90), ("30:00", 30), ("1:30", 2), ("48:00:00", 2880),
                                           ("2-00:00:00", 2880), ("1-12", 2160), ("0-00:00:30", 1)])
def test_slurm_time_limits_in_minutes(text, minutes):
    assert parse_time(text) == minutes


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("sbatch") is None, reason="needs Slurm's sbatch on PATH (tests/servers.py installs it)")
def test_gpus_per_task_reaches_the_job_script(tmp_path):
    import argparse
    from decomarl.studies.sweep.backends import add_backend_args, make_backend
    ap = argparse.ArgumentParser()
    add_backend_args(ap)
    args = ap.parse_args(["--backend", "slurm", "--time", "10", "--gpus-per-task", "2"])
    backend = make_backend(args, results=str(tmp_path))
    script = backend.executor(1)._executor._make_submission_file_text("echo", "0")
    assert "#SBATCH --gpus-per-node=2" in script.splitlines()
    plain = make_backend(ap.parse_args(["--backend", "slurm", "--time", "10"]), results=str(tmp_path))
    assert "--gpus" not in plain.executor(1)._executor._make_submission_file_text("echo", "0")
    with pytest.raises(SweepError, match="--num-gpus-per-run 0.0: must be positive"):
        make_backend(ap.parse_args(["--backend", "ray", "--address", "h:1", "--num-gpus-per-run", "0"]))


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="this machine has a CUDA GPU")
def test_a_gpu_run_for_a_cluster_passes_the_check_on_a_machine_without_one():
    from decomarl.studies.sweep.backends import validate_runs
    runs = expand("qmix", "pistonball", ["device=cuda"], [], [1])
    validate_runs(runs, here=False)  # the GPU is looked for where the run starts
    with pytest.raises(SweepError, match="device: 'cuda' asked for, but this torch"):
        validate_runs(runs, here=True)


def test_bad_input_is_one_line_before_any_run(tmp_path, capsys):
    res = tmp_path / "res"
    argv = ["--config=qmix", "--env-config=pistonball", "--seeds", "1", "--grid", "lr=0.001,fast",
            "with", *TINY, f"local_results_path={res}"]
    assert sweep_main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("decomarl sweep: error: [2] qmix on pistonball, seed 1, lr=fast: lr") and "\n" not in err
    assert not res.exists()  # nothing started, no log written
    assert sweep_main(["--config=qmix", "--env-config=pistonball", "--seeds", "1", "--partition", "p"]) == 2
    assert "--partition: an option of --backend slurm, not local" in capsys.readouterr().err
    assert sweep_main(["--config=qmix", "--env-config=pistonball", "--seeds", "1", "--backend", "slurm"]) == 2
    assert "--backend slurm needs --time" in capsys.readouterr().err
    assert sweep_main(["--config=qmix", "--env-config=pistonball", "--seeds", "1", "--only", "2"]) == 2
    assert "--only 2: no such run" in capsys.readouterr().err


@pytest.mark.parametrize("recipe, needle", [
    ({"steps": [{"name": "a", "config": "qmix", "env_config": "pistonball"}], "seed": [1]}, "unknown key 'seed'"),
    ({"seeds": [1], "steps": [{"name": "a", "config": "qmix", "env_config": "pistonball",
                               "with": {"transfer_from": "@b"}}]}, "with.transfer_from: @b is not an earlier step"),
    ({"seeds": [1], "steps": [{"name": "a", "config": "qmix", "env_config": "pistonball", "grid": {"lr": [1, 2]}},
                              {"name": "b", "config": "qmix", "env_config": "pistonball",
                               "with": {"transfer_from": "@a"}}]}, "@a has a grid"),
    ({"seeds": [1], "steps": [{"name": "a", "config": "qmix"}]}, r"steps\[0\]: env_config: required"),
    ({"steps": [{"name": "a", "config": "qmix", "env_config": "pistonball"}]}, "seeds: expected a list of integers"),
    ({"seeds": [1], "backend": {"slurm": {"partitions": "x"}},
      "steps": [{"name": "a", "config": "qmix", "env_config": "pistonball"}]},
     "backend.slurm: unknown key 'partitions'"),
    ({"seeds": [1], "backend": {"slurm": {"time": 21600}},  # what YAML makes of an unquoted 6:00:00
      "steps": [{"name": "a", "config": "qmix", "env_config": "pistonball"}]},
     "backend.slurm.time: expected a string .quote a H:M:S time"),
    ({"seeds": [1], "seeds_per_job": 0, "steps": [{"name": "a", "config": "qmix", "env_config": "pistonball"}]},
     "seeds_per_job: expected an integer >= 1, got 0"),
    ({"seeds": [1], "summary": {"threshold": [200, "high"]},
      "steps": [{"name": "a", "config": "qmix", "env_config": "pistonball"}]},
     "summary.threshold: expected a number or a list of numbers, got .200, 'high'."),
])
def test_bad_recipes_name_file_and_key(tmp_path, recipe, needle):
    path = tmp_path / "study.yaml"
    path.write_text(json.dumps(recipe))  # JSON is YAML
    with pytest.raises(SweepError, match=f"^{path}: .*{needle}"):
        load_recipe(str(path))


def test_recipe_seeds_per_job_packs_the_steps_without_a_source(tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text(json.dumps({"seeds": [1, 2, 3], "seeds_per_job": 2, "steps": [
        {"name": "train", "config": "qmix", "env_config": "pistonball"},
        {"name": "evaluate", "config": "qmix", "env_config": "pistonball",
         "with": {"transfer_from": "@train", "evaluate": True}}]}))
    train, evaluate = load_recipe(str(path)).steps
    assert [r.seeds for r in train.runs()] == [(1, 2), (3,)]
    assert [r.seeds for r in evaluate.runs()] == [(1,), (2,), (3,)]  # each run has its own source
    assert [r.seeds for r in load_recipe(str(path), seeds_per_job=3).steps[0].runs()] == [(1, 2, 3)]


def test_shipped_recipes_pass_the_config_check():
    """Every run of every recipe in experiments/ passes src/main.py's config check (a step that
    starts from an earlier step's run dirs is checked without that key)."""
    from decomarl.studies.experiment import check_recipe

    paths = sorted(glob.glob(os.path.join(ROOT, "experiments", "*.yaml")))
    names = {os.path.basename(p) for p in paths}
    assert {"pistonball_discrete.yaml", "pistonball_continuous.yaml", "swimmer_2x2.yaml", "swimmer_10x2.yaml",
            "swimmer_10x2_from_2x2.yaml", "transfer_15_to_100.yaml"} <= names
    for path in paths:
        recipe = load_recipe(path)
        check_recipe(recipe)
        assert all(len(s.seeds) == 5 for s in recipe.steps), path
    continuous = load_recipe(os.path.join(ROOT, "experiments", "pistonball_continuous.yaml"))
    assert sorted(s.config for s in continuous.steps) == ["facmac", "iql_continuous", "jad3", "jad3", "maddpg", "td3"]
    joint = continuous.step("jad3_joint").runs()  # the thesis's joint-update run clips its target noise at 0.5
    assert len(joint) == 5 and all({"actor_update=joint", "target_noise_clip=0.5"} <= set(r.updates) for r in joint)
    transfer = load_recipe(os.path.join(ROOT, "experiments", "transfer_15_to_100.yaml"))
    assert [[s.name for s in wave] for wave in transfer.levels()] == [["qmix_15"], ["evaluate_100", "finetune_100"]]
    swimmer = load_recipe(os.path.join(ROOT, "experiments", "swimmer_10x2_from_2x2.yaml"))
    assert [[s.name for s in wave] for wave in swimmer.levels()] == [["jad3_2x2", "scratch_10x2"], ["finetune_10x2"]]
    assert swimmer.step("finetune_10x2").refs  # each seed fine-tunes from its own 2x2 run


def test_decompose_recipe_compares_one_agent_with_splits_at_equal_sizes_and_budget():
    """experiments/decompose.yaml: TD3 on the whole action as one agent, JAD3 and FACMAC on the
    robot's limbs and on one dim per agent, of the env the command line names; the merged configs
    agree on the network sizes and the budget; one figure groups by method and partition."""
    from decomarl.main import prepare

    recipe = load_recipe(os.path.join(ROOT, "experiments", "decompose.yaml"), [1, 2],
                         ["env_args.id=Walker2d-v5", "t_max=300000"])
    steps = {s.name: s for s in recipe.steps}
    want = {"td3": ("td3", "1"), "jad3_auto": ("jad3", "auto"), "jad3_per_dim": ("jad3", "per_dim"),
            "facmac_auto": ("facmac", "auto"), "facmac_per_dim": ("facmac", "per_dim")}
    assert {n: (s.config, s.updates["env_args.partition"]) for n, s in steps.items()} == want
    assert all(s.env_config == "gym_split" and s.seeds == [1, 2] for s in recipe.steps)
    cfgs = {n: prepare(s.runs()[0].argv())[4] for n, s in steps.items()}
    same = ("actor_hidden_dim", "critic_hidden_dim", "batch_size", "buffer_size", "actor_lr", "critic_lr",
            "start_steps", "learning_starts", "t_max", "batch_size_run", "updates_per_round", "test_interval",
            "test_nepisode")
    for key in same:
        assert len({repr(c[key]) for c in cfgs.values()}) == 1, (key, {n: c[key] for n, c in cfgs.items()})
    assert all(c["env_args"]["id"] == "Walker2d-v5" and c["t_max"] == 300000 for c in cfgs.values())
    assert cfgs["td3"]["single_agent_view"] and not any(cfgs[n]["single_agent_view"] for n in want if n != "td3")
    (plot,) = recipe.plots
    assert plot["metric"] == "test_return_mean" and plot["group_by"] == ["config", "env_args.partition"]
    assert not plot.get("steps")  # every step in the one figure


# ------------------------------------------------------------------------------------ runs
@pytest.mark.slow
def test_a_failed_run_is_listed_with_the_command_that_reruns_exactly_it(tmp_path):
    """lr=1e6 makes QMIX's loss non-finite at once (the run FAILS); lr=0.001 completes."""
    res = tmp_path / "res"
    args = ["--config=qmix", "--env-config=pistonball", "--seeds", "1", "--grid", "lr=1e6,0.001",
            "--backend", "local", "--parallel", "2",
            "with", *TINY, "t_max=300", "grad_norm_clip=1e9", f"local_results_path={res}"]
    first = _module("decomarl sweep", args, tmp_path)
    assert first.returncode == 1, first.stdout[-3000:] + first.stderr[-3000:]
    out = first.stdout
    assert "decomarl sweep: 1 of 2 runs did not complete:" in out
    assert "  [1] qmix on pistonball, seed 1, lr=1e6: exit 1, FAILED, run dir " in out
    assert "[2] qmix on pistonball, seed 1, lr=0.001: COMPLETED" in out
    command = out.split("re-run exactly these:\n")[1].strip().splitlines()[0]
    argv = shlex.split(command)
    assert argv[:3] == [sys.executable, "-m", "decomarl"] and argv[3] == "sweep" and argv[argv.index("--only") + 1] == "1"
    assert argv[argv.index("--only") + 2] == "with"
    statuses = {_config(r)["lr"]: read_run(r)["status"]
                for r in sacred_run_dirs(str(res))}
    assert statuses == {1e6: "FAILED", 0.001: "COMPLETED"}

    again = subprocess.run(argv, cwd=str(tmp_path), capture_output=True, text=True, check=False, timeout=600)
    assert again.returncode == 1
    assert "[1] qmix on pistonball, seed 1, lr=1e6: FAILED" in again.stdout and "[2]" not in again.stdout
    runs = sacred_run_dirs(str(res))
    assert len(runs) == 3 and _config(runs[-1])["lr"] == 1e6
    assert again.stdout.split("re-run exactly these:\n")[1].strip() == command  # the same runs again
    logs = sorted(os.listdir(res / "sweeps"))  # the re-run's log beside the first, never over it
    failed_logs = [f for f in logs if f.endswith(("_lr=1e6_s1.log", "_lr=1e6_s1.log.1"))]
    assert len(failed_logs) == 2 and failed_logs[1] == failed_logs[0] + ".1"


@pytest.mark.slow
def test_a_recipe_step_starts_from_the_run_dirs_of_an_earlier_step(tmp_path):
    """Step ``evaluate`` (4 pistons) evaluates the agent weights of step ``train`` (3 pistons)
    of the same seed, also when train's seeds ran in one process (``--seeds-per-job 2``);
    runs.json, summary.md and the figure are written to the output folder."""
    recipe = tmp_path / "study.yaml"
    recipe.write_text(json.dumps({
        "description": "a two-step study", "seeds": [1, 2], "t_max": 300,
        "with": {"env_args": {"n_pistons": 3}, "batch_size": 2, "test_nepisode": 2, "test_interval": 300,
                 "log_interval": 300, "use_tensorboard": False},
        "backend": {"local": {"parallel": 2}},
        "plots": [{"metric": "test_return_mean", "group_by": ["env_args.n_pistons"]}],
        "summary": {"threshold": [-1000, 1000]},
        "steps": [{"name": "train", "config": "qmix", "env_config": "pistonball"},
                  {"name": "evaluate", "config": "qmix", "env_config": "pistonball",
                   "with": {"env_args.n_pistons": 4, "transfer_from": "@train", "evaluate": True}}]}))
    res, out = tmp_path / "res", tmp_path / "study"
    proc = _module("decomarl experiment", [str(recipe), "--seeds", "1", "2", "--seeds-per-job", "2", "--out", str(out),
                                           "with", f"local_results_path={res}"], tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    manifest = json.loads((out / "runs.json").read_text())
    assert sorted(manifest) == ["evaluate/1", "evaluate/2", "train/1"]  # both seeds of train in one job
    assert all(e["status"] == "COMPLETED" for e in manifest.values())
    trains = manifest["train/1"]["run_dirs"]
    assert manifest["train/1"]["seeds"] == [1, 2] and [_config(d)["seed"] for d in trains] == [1, 2]
    for seed, train in zip((1, 2), trains):
        (evaluate,) = manifest[f"evaluate/{seed}"]["run_dirs"]
        config = _config(evaluate)
        assert config["transfer_from"] == train and config["seed"] == seed  # the source of the same seed
        assert config["env_args"]["n_pistons"] == 4 and config["evaluate"]
        assert "transferred " in Path(evaluate, "cout.txt").read_text()
    summary = (out / "summary.md").read_text()
    assert "## train: qmix on pistonball" in summary and "## evaluate: qmix on pistonball" in summary
    assert f"| {trains[0]} | 1 |" in summary and f"| {trains[1]} | 2 |" in summary
    assert f"| {manifest['evaluate/2']['run_dirs'][0]} | 2 |" in summary
    assert "| first>=-1000 | first>=1000 |" in summary and "| 2/2 | 0/2 |" in summary  # a column per threshold
    if "decomarl.studies.plot is not installed" not in proc.stderr:
        assert (out / "test_return_mean.png").stat().st_size > 0, proc.stderr
    assert "decomarl experiment: all 3 runs COMPLETED" in proc.stdout


def _alive_with(tag: str) -> list[int]:
    """Pids of live processes whose command line contains ``tag``."""
    pids = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if tag.encode() in f.read():
                    pids.append(int(pid))
        except OSError:
            continue
    return pids


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stopped_sweep_stops_its_runs_with_a_checkpoint(tmp_path, signum):
    """Ctrl-C or SIGTERM to the sweep: the running run gets SIGTERM, saves a checkpoint and ends
    INTERRUPTED; the run not yet started never starts; no run process outlives the sweep. The
    sweep starts with SIGINT ignored, as a background job (``cmd &`` in a script) does."""
    res = tmp_path / "res"
    args = ["--config=qmix", "--env-config=pistonball", "--seeds", "1", "2", "--backend", "local",
            "with", *TINY, "t_max=1000000", f"local_results_path={res}"]
    sweep = subprocess.Popen([sys.executable, "-m", "decomarl.studies.sweep", *args], cwd=str(tmp_path),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))  # noqa: PLW1509
    try:
        deadline = time.time() + 120
        while not glob.glob(str(res / "sacred" / "*" / "*" / "1" / "metrics.json")):  # training started
            assert sweep.poll() is None and time.time() < deadline, sweep.communicate()
            time.sleep(0.5)
        time.sleep(2)
        sweep.send_signal(signum)
        out, err = sweep.communicate(timeout=120)
    finally:
        if sweep.poll() is None:
            sweep.kill()
        orphans = _alive_with(str(res))
        for pid in orphans:  # a failed test must not leave a training run behind
            os.kill(pid, signal.SIGKILL)
    assert sweep.returncode == 130, out[-2000:] + err[-2000:]
    assert not orphans, "a run outlived its sweep"
    runs = sacred_run_dirs(str(res))
    assert len(runs) == 1 and read_run(runs[0])["status"] == "INTERRUPTED"
    assert glob.glob(os.path.join(runs[0], "models", "*", "checkpoint.pt"))
    assert "1 of 2 runs did not complete" not in out and "2 of 2 runs did not complete" in out


def test_only_takes_run_ids_and_step_names():
    from types import SimpleNamespace
    from decomarl.studies.sweep.runs import SweepError, select
    runs = [SimpleNamespace(id=i) for i in ("jad3/1", "jad3/2", "jad3_joint/1", "facmac/1")]
    assert [r.id for r in select(runs, ["jad3"])] == ["jad3/1", "jad3/2"]  # not jad3_joint
    assert [r.id for r in select(runs, ["facmac/1", "jad3/2", "facmac"])] == ["facmac/1", "jad3/2"]
    with pytest.raises(SweepError, match="--only td3: no such run or step"):
        select(runs, ["td3"])


# ------------------------------------------------------------------ several seeds per job
def _fake_run(root: Path, seed: int, status: str, checkpoint: bool) -> str:
    run = root / str(seed)
    (run / "models" / "100").mkdir(parents=True)
    if checkpoint:
        (run / "models" / "100" / "checkpoint.pt").write_bytes(b"")
    (run / "config.json").write_text(json.dumps({"seed": seed}))
    (run / "run.json").write_text(json.dumps({"status": status}))
    return str(run)


@pytest.mark.parametrize("runs, resume, fresh", [
    ({}, [], (1, 2, 3)),
    ({3: ("INTERRUPTED", True), 1: ("INTERRUPTED", True)}, [1, 3], (2,)),
    ({1: ("COMPLETED", True), 2: ("INTERRUPTED", True), 3: ("INTERRUPTED", False)}, [2], (3,)),
    ({1: ("COMPLETED", True), 2: ("COMPLETED", False), 3: ("COMPLETED", True)}, [], ()),
])
def test_a_job_started_again_resumes_the_runs_it_can_and_starts_the_others(runs, resume, fresh, tmp_path):
    """A requeued job of seeds 1 2 3: runs with a checkpoint go on (together), COMPLETED ones are
    not run again, the seeds without a run or a checkpoint start afresh (their dead dirs dropped)."""
    from decomarl.studies.sweep.job import RunJob
    from decomarl.records.run_dir_file import read_run_dirs, write_run_dirs
    dirs = {s: _fake_run(tmp_path, s, *how) for s, how in runs.items()}
    state = str(tmp_path / "state")
    write_run_dirs(state, list(dirs.values()))
    (run,) = expand("qmix", "pistonball", [], [], [1, 2, 3], seeds_per_job=3)
    job = RunJob(run, str(tmp_path / "log"), state)
    got_resume, got_fresh, done = job.previous_runs()
    assert got_resume == [dirs[s] for s in resume] and got_fresh == fresh
    assert done == [d for s, d in dirs.items() if runs[s][0] == "COMPLETED"]
    assert sorted(read_run_dirs(state)) == sorted([*done, *got_resume])


@pytest.mark.slow
def test_a_packed_run_stopped_and_started_again_resumes_both_seeds_in_one_process(tmp_path):
    """``--seeds-per-job 2``: one job runs seeds 1 and 2 (``seeds_parallel=2``: at once); stopped (as
    a requeue stops it), the job started again resumes both run dirs and they complete."""
    from decomarl.studies.sweep.job import RunFailed, RunJob
    res = tmp_path / "res"
    (run,) = expand("qmix", "pistonball", [*TINY, "t_max=5000", "save_model=True", "save_model_interval=200",
                                           "seeds_parallel=2", f"local_results_path={res}"], [], [1, 2], seeds_per_job=2)
    job = RunJob(run, str(tmp_path / "log"), str(tmp_path / "state"), cwd=str(tmp_path))
    first: list = []
    thread = threading.Thread(target=lambda: first.append(pytest.raises(RunFailed, job)))
    thread.start()
    models = [res / "sacred" / "pistonball" / "qmix" / str(i) / "models" for i in (1, 2)]
    deadline = time.time() + 300
    while not all(m.is_dir() and any(m.iterdir()) for m in models):
        assert thread.is_alive() and time.time() < deadline, Path(job.log).read_text()[-3000:]
        time.sleep(0.5)
    job.stop()
    thread.join(timeout=120)
    assert first and first[0].value.result.reason == f"exit {128 + signal.SIGTERM}, INTERRUPTED"
    result = job()
    dirs = sacred_run_dirs(str(res))
    assert result.ok and result.run_dirs == dirs and len(dirs) == 2 and result.status == "COMPLETED"
    log = Path(job.log).read_text()
    assert f"resuming {dirs[0]}, {dirs[1]} in place" in log
    assert [log.count(f"[seed {s}] decomarl: interrupted: stopped by SIGTERM") for s in (1, 2)] == [1, 1]
    for d in dirs:
        record = read_run(d)
        assert record["status"] == "COMPLETED" and len(record["resumes"]) == 1
