"""A checkpoint whose weights hold NaN (written by hand: the training loop never saves one) is
refused in one line by ``evaluate=True``, ``transfer_from`` and ``decomarl.studies.render``: never scored."""
from __future__ import annotations

import os
import shutil

import pytest
import torch

from decomarl.training.checkpoint import FILE

from conftest import run_main, sacred_run_dirs

SMALL_QMIX = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3", "batch_size=2",
              "test_nepisode=2", "use_tqdm=False", "use_tensorboard=False"]


@pytest.fixture(scope="module")
def nan_run(tmp_path_factory):
    """A short QMIX run whose one checkpoint then has a NaN in its agent's first layer."""
    root = tmp_path_factory.mktemp("nan")
    proc = run_main([*SMALL_QMIX, "t_max=200", f"local_results_path={root / 'res'}"], cwd=str(root))
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run,) = sacred_run_dirs(str(root / "res"))
    (step,) = os.listdir(os.path.join(run, "models"))
    path = os.path.join(run, "models", step, FILE)
    ckpt = torch.load(path, weights_only=True)
    ckpt["learner"]["mac"]["agent.fc1.weight"][0, 0, 0] = float("nan")
    torch.save(ckpt, path)
    return run, path


@pytest.mark.parametrize("how", ["evaluate", "transfer_from"])
def test_main_refuses_a_nan_checkpoint(how, nan_run, tmp_path, capsys, monkeypatch):
    from decomarl.main import main
    run, path = nan_run
    monkeypatch.chdir(tmp_path)
    load = [f"checkpoint_path={run}", "evaluate=True"] if how == "evaluate" else [f"transfer_from={run}"]
    rc = main(["main.py", *SMALL_QMIX, *load, f"local_results_path={tmp_path / 'res'}"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, lines
    assert path in lines[0] and "1 tensor(s) hold NaN or inf (first mac.agent.fc1.weight)" in lines[0], lines[0]
    assert os.listdir(tmp_path) == []


def test_render_refuses_a_nan_checkpoint(nan_run, tmp_path, capsys):
    from decomarl.studies.render import main
    run, path = nan_run
    out = tmp_path / "x.gif"
    rc = main([run, "--out", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and lines[-1].startswith("decomarl render: error: ") and path in lines[-1] \
        and "NaN or inf" in lines[-1], lines
    assert not out.exists()
