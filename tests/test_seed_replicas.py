"""Several seeds in one process (``seeds: [...]``).

* ``seeds=[a, b]`` writes two ordinary run dirs
  whose metrics equal those of the runs ``seed=a`` and ``seed=b`` (updated replica by replica:
  bit for bit; with the joint update: to float tolerance in the first log window).
* SIGTERM stops every seed's run with a checkpoint; the runs then resume together in one process
  (``resume=[<dir>,<dir>]``), or each on its own, exactly as the uninterrupted runs of their seeds.
"""
from __future__ import annotations

import os
import signal
import time

import pytest

from conftest import assert_completed, read_metrics, read_run, run_main, sacred_run_dirs, start_main
from decomarl.config_loader import ConfigError, build_config
from decomarl.main import resumed_group
from decomarl.utils.run_dir_file import RUN_DIR_FILE, read_run_dirs


# ------------------------------------------------------------------------------ through src/main.py
SHORT = ["t_max=500", "test_interval=250", "log_interval=250", "test_nepisode=2", "save_model=False",
         "use_tensorboard=False", "use_tqdm=False"]
RUNS = {"qmix": ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=5", "batch_size=2",
                 "env_args.max_cycles=50", *SHORT],
        "jad3": ["--config=jad3", "--env-config=pistonball_continuous", "with", "env_args.n_pistons=5",
                 "start_steps=200", "learning_starts=200", "env_args.max_cycles=50", *SHORT]}
RATES = ("env_steps_per_s", "updates_per_s")  # wall-clock rates differ between any two runs


def curves(run_dir: str) -> dict[str, list[float]]:
    return {k: v["values"] for k, v in read_metrics(run_dir).items() if k not in RATES}


def train(tmp_path, alg: str, *updates: str) -> list[str]:
    proc = run_main([*RUNS[alg], f"local_results_path={tmp_path}", *updates], cwd=str(tmp_path))
    dirs = sacred_run_dirs(str(tmp_path))
    for d in dirs:
        assert_completed(proc, d)
    return dirs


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
@pytest.mark.parametrize("alg", list(RUNS))
def test_seeds_write_one_ordinary_run_per_seed(alg, single_runs, tmp_path):
    """Replica by replica (QMIX always, JAD3 with ``replica_update: each``, the CPU default): each
    run is bit for bit the run of its seed."""
    dirs = train(tmp_path, alg, "seeds=[1,2]", "replica_update=each")
    assert len(dirs) == 2
    for run_dir, seed in zip(dirs, (1, 2)):
        assert read_run(run_dir)["status"] == "COMPLETED"
        with open(os.path.join(run_dir, "config.json")) as f:
            text = f.read()
        assert f'"seed": {seed},' in text and '"seeds": null' in text
        with open(os.path.join(run_dir, "cout.txt")) as f:
            assert "finished:" in f.read()
        assert curves(run_dir) == single_runs[(alg, seed)]


@pytest.mark.slow
def test_seeds_with_the_joint_update_match_their_single_runs_to_float_tolerance(single_runs, tmp_path):
    """JAD3's replicas share one vmapped update: the first log window agrees to float precision
    (later the tiny differences change which actions are taken and the curves part)."""
    dirs = train(tmp_path, "jad3", "seeds=[1,2]", "replica_update=joint")
    for run_dir, seed in zip(dirs, (1, 2)):
        got, want = curves(run_dir), single_runs[("jad3", seed)]
        assert got["test_return_mean"][0] == want["test_return_mean"][0]  # the untrained policy
        for key in ("critic_loss", "q_taken_mean", "critic_grad_norm"):
            assert got[key][0] == pytest.approx(want[key][0], rel=1e-4), key
    assert curves(dirs[0])["critic_loss"][0] != curves(dirs[1])["critic_loss"][0]


def interrupted_seed_runs(tmp_path, long: list[str]) -> list[str]:
    """The run dirs of ``seeds=[1,2]`` stopped by SIGTERM once both have a checkpoint."""
    proc = start_main([*long, f"local_results_path={tmp_path / 'res'}", "seeds=[1,2]"], cwd=str(tmp_path))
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
@pytest.mark.parametrize("together", [True, False], ids=["resumed_together", "resumed_alone"])
def test_sigterm_stops_every_seed_and_the_runs_resume_exactly(together, tmp_path):
    long = [*RUNS["qmix"], "t_max=2000", "save_model=True", "save_model_interval=250"]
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


@pytest.mark.parametrize("change, error", [
    (lambda cfgs: cfgs[1].update(lr=0.1), "lr 0.1 differs from"),
    (lambda cfgs: cfgs[1].update(seed=cfgs[0]["seed"]), "two of these runs have seed"),
])
def test_runs_resumed_together_must_differ_only_in_seed(change, error):
    cfgs = [{**build_config("qmix", "pistonball", {}), "seed": i, "resume": f"run{i}"} for i in (1, 2)]
    assert resumed_group(cfgs)["seeds"] == [1, 2]
    change(cfgs)
    with pytest.raises(ConfigError, match=error):
        resumed_group(cfgs)
