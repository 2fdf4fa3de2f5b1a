"""``seeds=[...]``: each seed an ordinary run, in a process of its own.

* ``seeds=[a, b]`` writes two ordinary run dirs whose metrics equal, bit for bit, those of the runs
  ``seed=a`` and ``seed=b`` alone, one at a time or two at once (``seeds_parallel=2``).
* SIGTERM stops every running seed with a checkpoint; the runs then resume from a list
  (``resume=[<dir>,<dir>]``) or each on its own, exactly as the uninterrupted runs of their seeds.
"""
from __future__ import annotations

import os
import signal
import time

import pytest

from conftest import assert_completed, read_metrics, read_run, run_main, sacred_run_dirs, start_main
from decomarl.records.run_dir_file import RUN_DIR_FILE, read_run_dirs
from decomarl.training.seeds import seed_runs

SHORT = ["t_max=500", "test_interval=250", "log_interval=250", "test_nepisode=2", "save_model=False",
         "use_tensorboard=False", "use_tqdm=False"]
RUNS = {"qmix": ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=5", "batch_size=2",
                 "env_args.max_cycles=50", *SHORT],
        "jad3": ["--config=jad3", "--env-config=pistonball_continuous", "with", "env_args.n_pistons=5",
                 "start_steps=200", "learning_starts=200", "env_args.max_cycles=50", *SHORT]}
RATES = ("env_steps_per_s", "updates_per_s")  # wall-clock rates differ between any two runs


def curves(run_dir: str) -> dict[str, list[float]]:
    return {k: v["values"] for k, v in read_metrics(run_dir).items() if k not in RATES}


def train(tmp_path, alg: str, *updates: str) -> tuple[list[str], str]:
    proc = run_main([*RUNS[alg], f"local_results_path={tmp_path}", *updates], cwd=str(tmp_path))
    dirs = sacred_run_dirs(str(tmp_path))
    for d in dirs:
        assert_completed(proc, d)
    return dirs, proc.stderr


@pytest.fixture(scope="module")
def single_runs(tmp_path_factory):
    """The runs seed=1 and seed=2 of each config, one process each, two at a time."""
    jobs = [(alg, s, tmp_path_factory.mktemp(f"{alg}{s}")) for alg in RUNS for s in (1, 2)]
    out = {}
    for pair in (jobs[:2], jobs[2:]):
        procs = [(alg, s, d, start_main([*RUNS[alg], f"local_results_path={d}", f"seed={s}"], cwd=str(d)))
                 for alg, s, d in pair]
        for alg, s, d, p in procs:
            _, err = p.communicate(timeout=600)
            assert p.returncode == 0, err[-3000:]
            out[(alg, s)] = curves(sacred_run_dirs(str(d))[0])
    return out


@pytest.mark.slow
@pytest.mark.parametrize("alg, parallel", [("qmix", 1), ("jad3", 2)])
def test_seeds_write_one_ordinary_run_per_seed(alg, parallel, single_runs, tmp_path):
    dirs, err = train(tmp_path, alg, "seeds=[1,2]", f"seeds_parallel={parallel}")
    assert len(dirs) == 2
    for run_dir, seed in zip(dirs, (1, 2)):  # run ids follow the list
        assert read_run(run_dir)["status"] == "COMPLETED"
        with open(os.path.join(run_dir, "config.json")) as f:
            text = f.read()
        assert f'"seed": {seed},' in text and '"seeds": null' in text
        with open(os.path.join(run_dir, "cout.txt")) as f:
            assert "finished:" in f.read()
        assert curves(run_dir) == single_runs[(alg, seed)]
    assert all(line.startswith(("[seed 1] ", "[seed 2] ")) for line in err.splitlines() if line.strip()), err


def test_each_seed_runs_with_its_own_seed_or_run_dir():
    argv = ["src/main.py", "--config=qmix", "--env-config=pistonball", "with", "lr=0.01", "seeds=[3,4]",
            "seeds_parallel=2"]
    runs = seed_runs(argv, {"seeds": [3, 4]})
    assert [(r.label, r.updates) for r in runs] == [("[seed 3]", ["lr=0.01", "seed=3", "use_tqdm=False"]),
                                                    ("[seed 4]", ["lr=0.01", "seed=4", "use_tqdm=False"])]
    runs = seed_runs([*argv[:4], "resume=[a/1,a/2]"], {"resume": ["a/1", "a/2"]})
    assert [(r.label, r.updates) for r in runs] == [("[1]", ["resume=a/1"]), ("[2]", ["resume=a/2"])]


def interrupted_seed_runs(tmp_path, long: list[str]) -> list[str]:
    """The run dirs of ``seeds=[1,2] seeds_parallel=2`` stopped by SIGTERM once both have a checkpoint."""
    proc = start_main([*long, f"local_results_path={tmp_path / 'res'}", "seeds=[1,2]", "seeds_parallel=2"],
                      cwd=str(tmp_path))
    models = [tmp_path / "res" / "sacred" / "pistonball" / "qmix" / str(i) / "models" for i in (1, 2)]
    deadline = time.time() + 300
    while not all(m.is_dir() and any(m.iterdir()) for m in models):
        assert proc.poll() is None and time.time() < deadline, proc.stderr.read() if proc.poll() is not None else ""
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    dirs = sacred_run_dirs(str(tmp_path / "res"))
    assert [read_run(d)["status"] for d in dirs] == ["INTERRUPTED", "INTERRUPTED"], err
    return dirs


@pytest.mark.slow
@pytest.mark.parametrize("together", [True, False], ids=["resumed_from_a_list", "resumed_alone"])
def test_sigterm_stops_every_seed_and_the_runs_resume_exactly(together, tmp_path):
    long = [*RUNS["qmix"], "t_max=5000", "save_model=True", "save_model_interval=250"]  # seed 1 outlasts seed 2's start
    ref = start_main([*long, f"local_results_path={tmp_path / 'ref'}", "seeds=[1,2]"], cwd=str(tmp_path))
    dirs = interrupted_seed_runs(tmp_path, long)
    file = tmp_path / "run_dirs.txt"
    resume = f"resume=[{dirs[0]},{dirs[1]}]" if together else f"resume={dirs[0]}"
    resumed = run_main(["--config=qmix", "--env-config=pistonball", "with", resume], cwd=str(tmp_path),
                       env={RUN_DIR_FILE: str(file)})
    ref.communicate(timeout=300)
    refs = sacred_run_dirs(str(tmp_path / "ref"))
    for run_dir, want in list(zip(dirs, refs))[:2 if together else 1]:
        assert_completed(resumed, run_dir)
        assert curves(run_dir) == curves(want)
    assert read_run_dirs(str(file)) == [os.path.abspath(d) for d in dirs[:2 if together else 1]]
    if not together:
        assert read_run(dirs[1])["status"] == "INTERRUPTED"
