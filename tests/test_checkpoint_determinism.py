"""Same seed -> identical metrics; other seed -> different; checkpoints evaluate and resume.

Runs ``src/main.py`` in subprocesses (Sacred writes ``metrics.json`` into each run dir). The
three training runs start together, then the evaluate and resume runs start together.
"""
from __future__ import annotations

import os

import pytest
import torch

from decomarl.training.checkpoint import find_checkpoint

from conftest import read_metrics, read_run, sacred_run_dirs, start_main

N_PISTONS = 4
T_MAX = 1500
COMMON = [f"env_args.n_pistons={N_PISTONS}", "batch_size=4", "test_nepisode=5", "test_interval=500",
          "log_interval=500", "save_model=True", "save_model_interval=700", "epsilon_anneal_time=1000",
          "target_update_interval=10", "use_tensorboard=False", "use_tqdm=False"]


def _launch(root, name: str, updates: list[str]):
    results = root / name
    proc = start_main(["--config=qmix", "--env-config=pistonball", "with", f"local_results_path={results}",
                       *COMMON, *updates], cwd=str(root))
    return proc, results


def _finish(proc, results) -> str:
    _, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr[-3000:]
    runs = sacred_run_dirs(str(results))
    assert len(runs) == 1, runs
    assert read_run(runs[0])["status"] == "COMPLETED"
    return runs[0]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("det")
    started = {name: _launch(root, name, [f"seed={seed}", f"t_max={T_MAX}"])
               for name, seed in (("a1", 1), ("a2", 1), ("b", 2))}
    dirs = {name: _finish(*p) for name, p in started.items()}
    saved_t = max(int(d) for d in os.listdir(os.path.join(dirs["a1"], "models")))
    started = {
        "eval": _launch(root, "eval", ["seed=5", f"t_max={T_MAX}", f"checkpoint_path={dirs['a1']}", "evaluate=True"]),
        "resume": _launch(root, "resume", ["seed=1", f"t_max={saved_t + 500}", f"checkpoint_path={dirs['a1']}"]),
    }
    dirs.update({name: _finish(*p) for name, p in started.items()})
    dirs["saved_t"] = saved_t
    return dirs


def _series(run_dir: str, key: str) -> tuple[list, list]:
    m = read_metrics(run_dir)
    assert key in m, f"{key} not logged; have {sorted(m)}"
    return m[key]["steps"], m[key]["values"]


@pytest.mark.slow  # five runs of main.py (~40 s)
def test_same_seed_gives_identical_metrics(runs):
    for key in ("test_return_mean", "test_ep_length_mean", "loss", "return_mean", "q_taken_mean", "grad_norm"):
        s1, v1 = _series(runs["a1"], key)
        s2, v2 = _series(runs["a2"], key)
        assert s1 == s2, key
        assert v1 == v2, key  # exactly, not approximately
    steps, values = _series(runs["a1"], "loss")
    assert len(values) >= 2  # updates really happened
    steps, tests = _series(runs["a1"], "test_return_mean")
    assert steps[0] == 0 and steps[-1] >= T_MAX and len(tests) >= 4


@pytest.mark.slow  # five runs of main.py (~40 s)
def test_same_seed_gives_identical_weights(runs):
    def final(run_dir):
        models = os.path.join(run_dir, "models")
        t = max(int(d) for d in os.listdir(models))
        return t, torch.load(os.path.join(models, str(t), "checkpoint.pt"), weights_only=True)

    (t1, c1), (t2, c2) = final(runs["a1"]), final(runs["a2"])
    assert t1 == t2
    for k, v in c1["learner"]["mac"].items():
        assert torch.equal(v, c2["learner"]["mac"][k]), k
    for k, v in c1["learner"]["mixer"].items():
        assert torch.equal(v, c2["learner"]["mixer"][k]), k


@pytest.mark.slow  # five runs of main.py (~40 s)
def test_other_seed_gives_different_metrics(runs):
    _, l1 = _series(runs["a1"], "loss")
    _, lb = _series(runs["b"], "loss")
    assert l1 != lb
    _, r1 = _series(runs["a1"], "return_mean")
    _, rb = _series(runs["b"], "return_mean")
    assert r1 != rb


@pytest.mark.slow  # five runs of main.py (~40 s)
def test_checkpoints_saved_at_intervals_and_end(runs):
    models = os.path.join(runs["a1"], "models")
    steps = sorted(int(d) for d in os.listdir(models))
    assert all(os.path.isfile(os.path.join(models, str(s), "checkpoint.pt")) for s in steps)
    assert len(steps) >= 3  # ~700, ~1400 and the final one
    final_t = _series(runs["a1"], "test_return_mean")[0][-1]
    assert steps[-1] == final_t == runs["saved_t"]
    ckpt = torch.load(os.path.join(models, str(steps[-1]), "checkpoint.pt"), weights_only=True)
    assert ckpt["t_env"] == steps[-1] and ckpt["n_updates"] > 0 and ckpt["episodes"] > 0


@pytest.mark.slow  # five runs of main.py (~40 s)
def test_evaluate_from_checkpoint_reproduces_final_test(runs):
    _, saved = _series(runs["a1"], "test_return_mean")
    _, saved_len = _series(runs["a1"], "test_ep_length_mean")
    steps, evals = _series(runs["eval"], "test_return_mean")
    assert evals == [saved[-1]]  # one test phase, same greedy policy, same fixed test seeds
    assert _series(runs["eval"], "test_ep_length_mean")[1] == [saved_len[-1]]
    assert steps == [runs["saved_t"]]  # logged at the checkpoint's t_env
    assert not os.path.isdir(os.path.join(runs["eval"], "models")) or not os.listdir(
        os.path.join(runs["eval"], "models"))
    assert "loss" not in read_metrics(runs["eval"])  # no training


@pytest.mark.slow  # five runs of main.py (~40 s)
def test_resume_continues_from_checkpoint(runs):
    saved_t = runs["saved_t"]
    steps, tests = _series(runs["resume"], "test_return_mean")
    assert steps[0] > saved_t  # training continues from the loaded t_env (the test there was the saved run's)
    assert steps[-1] >= saved_t + 500
    ep_steps, episodes = _series(runs["resume"], "episode")
    ckpt = torch.load(os.path.join(runs["a1"], "models", str(saved_t), "checkpoint.pt"), weights_only=True)
    assert min(ep_steps) > saved_t and episodes[0] > ckpt["episodes"]  # episode count continues
    new = sorted(int(d) for d in os.listdir(os.path.join(runs["resume"], "models")))
    assert new[0] > saved_t and new[-1] >= saved_t + 500
    resumed = torch.load(os.path.join(runs["resume"], "models", str(new[-1]), "checkpoint.pt"), weights_only=True)
    assert resumed["n_updates"] > ckpt["n_updates"]


# ------------------------------------------------------------------------------ find_checkpoint
def test_find_checkpoint_paths_and_load_step(tmp_path):
    run = tmp_path / "run"
    for t in (100, 800, 1500):
        (run / "models" / str(t)).mkdir(parents=True)
        (run / "models" / str(t) / "checkpoint.pt").write_bytes(b"x")
    (run / "models" / "2000").mkdir()  # no file inside: ignored
    f = lambda t: str(run / "models" / str(t) / "checkpoint.pt")  # noqa: E731
    assert find_checkpoint(str(run)) == f(1500)
    assert find_checkpoint(str(run / "models")) == f(1500)
    assert find_checkpoint(f(100)) == f(100)
    assert find_checkpoint(str(run), load_step=300) == f(100)
    assert find_checkpoint(str(run), load_step=700) == f(800)
    assert find_checkpoint(str(run), load_step=10**6) == f(1500)
    with pytest.raises(FileNotFoundError, match="no such file or directory"):
        find_checkpoint(str(tmp_path / "nope"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no checkpoints"):
        find_checkpoint(str(tmp_path / "empty"))
