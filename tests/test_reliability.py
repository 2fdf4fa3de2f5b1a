"""Failures are loud, early and harmless: NaN guard, checkpoints that fail clearly, SIGTERM, kill -9.

Subprocess runs go through ``src/main.py``; bad checkpoints are checked in-process through
``decomarl.main.main`` (exit 2, one line, no run directory).
"""
from __future__ import annotations

import json
import os
import signal
import time

import pytest
import torch

from decomarl.training.checkpoint import FILE, load_checkpoint, non_finite_tensors, remove_stale_tmp, save_checkpoint

from conftest import make_cfg, read_run, run_main, sacred_run_dirs, start_main

SMALL_QMIX = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3", "batch_size=2",
              "test_nepisode=2", "use_tqdm=False", "use_tensorboard=False"]


def _one_line_error(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert lines and lines[-1].startswith("decomarl: "), stderr[-2000:]
    return lines[-1]


# ------------------------------------------------------------------------------------ NaN guard
def test_nan_loss_fails_the_run_with_one_line(tmp_path):
    """QMIX with lr=1e6 diverges: the run stops at once, FAILED, exit 1, naming the stat and t_env."""
    res = tmp_path / "res"
    proc = run_main([*SMALL_QMIX, "t_max=3000", "lr=1e6", "grad_norm_clip=1e9", "test_interval=500",
                     "log_interval=500", f"local_results_path={res}"], cwd=str(tmp_path))
    assert proc.returncode == 1, proc.stderr[-2000:]
    line = _one_line_error(proc.stderr)
    assert "non-finite " in line and "at t_env" in line and "update" in line, line  # loss or grad_norm first
    (run,) = sacred_run_dirs(str(res))
    assert read_run(run)["status"] == "FAILED"
    assert "non-finite" in open(os.path.join(run, "cout.txt")).read()
    assert not os.path.isdir(os.path.join(run, "models"))  # nothing saved from the diverged weights


class _DivergingLearner:
    """Wraps a learner: from update ``at`` on, its weights become NaN and it reports a NaN loss."""

    def __init__(self, inner, at: int) -> None:
        self.inner, self.at, self.n = inner, at, 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def train(self, batch, t_env):
        self.n += 1
        stats = self.inner.train(batch, t_env)
        if self.n >= self.at:
            with torch.no_grad():
                for p in self.inner.mac.parameters():
                    p.fill_(float("nan"))
            stats["loss"] = float("nan")
        return stats


def test_nan_keeps_the_last_finite_checkpoint(tmp_path, monkeypatch):
    """Checkpoints before the divergence stay; none is written after it, and every saved tensor is finite."""
    import decomarl.training.trainer as run_module

    cfg = make_cfg("qmix", "pistonball", {"env_args.n_pistons": 3, "batch_size": 2, "test_nepisode": 2,
                                          "t_max": 3000, "save_model_interval": 100, "use_tqdm": False})
    real = run_module.learners.get(cfg.learner)
    monkeypatch.setattr(run_module.learners, "get", lambda name: (lambda *a: _DivergingLearner(real(*a), at=60)))
    from decomarl.errors import NonFiniteError
    from decomarl.training.trainer import Trainer
    from conftest import RecordingLogger

    exp = Trainer(cfg, RecordingLogger(), str(tmp_path))
    with pytest.raises(NonFiniteError, match=r"^non-finite loss \(nan\) at t_env \d+, update 60; .*last checkpoint"):
        exp.train()
    exp.close()
    steps = sorted(int(d) for d in os.listdir(tmp_path / "models"))
    assert steps, "no checkpoint before the divergence"
    for s in steps:
        ckpt = torch.load(tmp_path / "models" / str(s) / FILE, weights_only=True)
        assert non_finite_tensors(ckpt["learner"]) == []
        assert ckpt["n_updates"] < 60


def test_checkpoint_is_never_written_from_non_finite_weights(tmp_path):
    from decomarl.errors import NonFiniteError
    state = {"learner": {"mac": {"w": torch.tensor([1.0, float("inf")])}}}
    with pytest.raises(NonFiniteError, match="mac.w"):
        save_checkpoint(str(tmp_path), 10, state)
    assert not (tmp_path / "models" / "10" / FILE).exists()


def test_nan_action_stops_the_runner():
    """An actor that outputs NaN never reaches the env."""
    from decomarl.errors import NonFiniteError
    from decomarl.registry import controllers, runners

    cfg = make_cfg("jad3", "pistonball_continuous", {"env_args.n_pistons": 3, "test_nepisode": 2, "start_steps": 0})
    runner = runners.get(cfg.runner)(cfg)
    mac = controllers.get(cfg.mac)(runner.info, cfg)
    runner.setup(mac)
    with torch.no_grad():
        for p in mac.parameters():
            p.fill_(float("nan"))
    try:
        with pytest.raises(NonFiniteError, match="non-finite action"):
            runner.run(test_mode=False)
    finally:
        runner.close()


# ------------------------------------------------------------------------------ bad checkpoints
@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    """A short QMIX run (3 pistons) with two checkpoints."""
    root = tmp_path_factory.mktemp("saved")
    res = root / "res"
    proc = run_main([*SMALL_QMIX, "t_max=400", "test_interval=200", "log_interval=200", "save_model_interval=150",
                     f"local_results_path={res}"], cwd=str(root))
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run,) = sacred_run_dirs(str(res))
    return run


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch /tmp/decomarl_pwned",))


def _bad_file(kind: str, path, saved_run) -> None:
    good = os.path.join(saved_run, "models", sorted(os.listdir(os.path.join(saved_run, "models")), key=int)[-1], FILE)
    if kind == "random_bytes":
        path.write_bytes(os.urandom(4096))
    elif kind == "truncated":
        data = open(good, "rb").read()
        path.write_bytes(data[: len(data) // 2])
    elif kind == "malicious_pickle":
        torch.save({"learner": _Evil(), "t_env": 1}, path)
    elif kind == "not_a_checkpoint":
        torch.save({"weights": torch.zeros(3)}, path)


@pytest.mark.parametrize("kind, needle", [("random_bytes", "not a checkpoint"), ("truncated", "not a checkpoint or truncated"),
                                          ("malicious_pickle", "refused"), ("not_a_checkpoint", "not a DecoMARL")])
def test_bad_checkpoint_file_is_one_line_before_the_run(kind, needle, saved_run, tmp_path, capsys, monkeypatch):
    from decomarl.main import main
    bad = tmp_path / "bad.pt"
    _bad_file(kind, bad, saved_run)
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    rc = main(["main.py", *SMALL_QMIX, f"checkpoint_path={bad}", f"local_results_path={work / 'res'}"])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and needle in lines[0], err
    assert os.listdir(work) == []  # no run directory
    assert not os.path.exists("/tmp/decomarl_pwned")


@pytest.mark.parametrize("updates, needle", [
    (["--config=vdn", "--env-config=pistonball", "with", "env_args.n_pistons=3"], "mixer"),  # another method
    (["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=4"], "n_agents 3, this run has 4"),
    (["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3", "hidden_dim=32"], "shape mismatch at"),
    (["--config=jad3", "--env-config=pistonball_continuous", "with", "env_args.n_pistons=3"], "learner 'q_learner'"),
])
def test_checkpoint_of_another_config_is_one_line(updates, needle, saved_run, tmp_path, capsys, monkeypatch):
    from decomarl.main import main
    monkeypatch.chdir(tmp_path)
    rc = main(["main.py", *updates, f"checkpoint_path={saved_run}", "evaluate=True", "test_nepisode=2",
               f"local_results_path={tmp_path / 'res'}"])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "checkpoint_path" in lines[0], err
    assert os.listdir(tmp_path) == []


def test_truncated_newest_checkpoint_falls_back_with_a_warning(saved_run, tmp_path):
    import shutil
    run = tmp_path / "run"
    shutil.copytree(saved_run, run)
    steps = sorted(os.listdir(run / "models"), key=int)
    newest = run / "models" / steps[-1] / FILE
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 3])
    warnings = []
    path, ckpt = load_checkpoint(str(run), 0, warn=warnings.append)
    assert path == str(run / "models" / steps[-2] / FILE) and ckpt["t_env"] == int(steps[-2])
    assert len(warnings) == 1 and "truncated" in warnings[0] and steps[-2] in warnings[0]
    with pytest.raises(Exception, match="truncated"):  # asked for by step: no silent substitute
        load_checkpoint(str(run), int(steps[-1]))


def test_stale_tmp_files_are_removed(tmp_path):
    stale = tmp_path / "models" / "100"
    stale.mkdir(parents=True)
    (stale / (FILE + ".tmp")).write_bytes(b"half a checkpoint")
    save_checkpoint(str(tmp_path), 200, {"learner": {"w": torch.ones(2)}})
    assert not (stale / (FILE + ".tmp")).exists()
    assert (tmp_path / "models" / "200" / FILE).exists()
    (stale / (FILE + ".tmp")).write_bytes(b"x")
    assert remove_stale_tmp(str(tmp_path / "models"), older_than_s=3600) == []  # a fresh one may be a live save


# ---------------------------------------------------------------------------- signals and kills
def _wait_for(predicate, proc, timeout: float = 240.0) -> None:
    t0 = time.time()
    while not predicate():
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        assert time.time() - t0 < timeout, "timed out"
        time.sleep(0.05)


@pytest.mark.slow
def test_sigterm_saves_a_checkpoint_and_ends_interrupted(tmp_path):
    res = tmp_path / "res"
    proc = start_main([*SMALL_QMIX, "t_max=100000", "test_interval=300", "log_interval=300",
                       "save_model_interval=100000", f"local_results_path={res}"], cwd=str(tmp_path))
    _wait_for(lambda: any(os.path.exists(os.path.join(r, "metrics.json")) and "loss" in open(
        os.path.join(r, "metrics.json")).read() for r in sacred_run_dirs(str(res))), proc)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, stderr[-2000:]
    line = _one_line_error(stderr)
    assert line.startswith("decomarl: interrupted: stopped by SIGTERM at t_env"), line
    (run,) = sacred_run_dirs(str(res))
    assert read_run(run)["status"] == "INTERRUPTED"
    (step,) = os.listdir(os.path.join(run, "models"))
    assert f"t_env {step}" in line
    metrics = json.load(open(os.path.join(run, "metrics.json")))
    assert max(metrics["loss"]["steps"]) <= int(step)


def test_sigterm_while_the_run_sets_up_ends_interrupted_not_running(tmp_path):
    """A cluster job cancelled right after its run record exists (envs and networks still being
    built): status INTERRUPTED and exit 143, never a RUNNING record left behind."""
    res = tmp_path / "res"
    proc = start_main([*SMALL_QMIX, "t_max=100000", f"local_results_path={res}"], cwd=str(tmp_path))
    _wait_for(lambda: any(os.path.exists(os.path.join(r, "run.json")) for r in sacred_run_dirs(str(res))), proc)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, stderr[-2000:]
    assert _one_line_error(stderr).startswith("decomarl: interrupted: stopped by SIGTERM"), stderr[-2000:]
    (run,) = sacred_run_dirs(str(res))
    assert read_run(run)["status"] == "INTERRUPTED"


@pytest.mark.slow
def test_kill_9_keeps_metrics_up_to_the_last_log_interval(tmp_path):
    res = tmp_path / "res"
    proc = start_main([*SMALL_QMIX, "t_max=100000", "test_interval=100000", "log_interval=200",
                       "save_model=False", f"local_results_path={res}"], cwd=str(tmp_path))

    def logged_twice():
        for r in sacred_run_dirs(str(res)):
            try:
                return len(json.load(open(os.path.join(r, "metrics.json")))["loss"]["steps"]) >= 2
            except (OSError, KeyError, ValueError):
                return False
        return False

    _wait_for(logged_twice, proc)
    proc.kill()
    proc.communicate()
    (run,) = sacred_run_dirs(str(res))
    metrics = json.load(open(os.path.join(run, "metrics.json")))  # a whole JSON file, never a cut one
    assert len(metrics["loss"]["steps"]) >= 2 and len(metrics["return_mean"]["steps"]) >= 2
