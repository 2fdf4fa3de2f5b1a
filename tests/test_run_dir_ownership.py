"""One process at a time per run dir, and a resume that only goes on where there is something
to go on with: two real processes on one run dir, a resume of a completed run, a resume with
other config files. Each refusal is one line, and the run dir is left as it was."""
from __future__ import annotations

import json
import os
import signal
import time

import pytest

from conftest import read_run, run_main, sacred_run_dirs, start_main

SMALL_QMIX = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3", "batch_size=2",
              "test_nepisode=2", "use_tqdm=False", "use_tensorboard=False"]


def _snapshot(run: str) -> dict[str, bytes]:
    out = {}
    for dirpath, _, files in os.walk(run):
        for f in files:
            p = os.path.join(dirpath, f)
            out[os.path.relpath(p, run)] = open(p, "rb").read()
    return out


def test_second_process_resuming_a_live_run_is_refused_naming_its_pid(tmp_path):
    res = tmp_path / "res"
    live = start_main([*SMALL_QMIX, "t_max=1000000", "test_interval=200", "log_interval=200",
                       "save_model_interval=200", f"local_results_path={res}"], cwd=str(tmp_path))
    t0 = time.time()
    while not any(os.path.isdir(os.path.join(r, "models")) for r in sacred_run_dirs(str(res))):
        assert live.poll() is None, live.communicate()[1][-3000:]
        assert time.time() - t0 < 240
        time.sleep(0.05)
    (run,) = sacred_run_dirs(str(res))
    second = run_main(["--config=qmix", "--env-config=pistonball", "with", f"resume={run}"], cwd=str(tmp_path))
    lines = second.stderr.strip().splitlines()
    assert second.returncode == 2 and len(lines) == 1, second.stderr[-3000:]
    assert lines[0] == (f"decomarl: error: resume={run}: the run is in use by process {live.pid} (it holds "
                        f"{run}/.lock); wait for it to end or stop it first"), lines[0]
    assert live.poll() is None  # the live run goes on untouched
    live.send_signal(signal.SIGTERM)
    _, stderr = live.communicate(timeout=120)
    assert live.returncode == 128 + signal.SIGTERM, stderr[-2000:]
    assert read_run(run)["status"] == "INTERRUPTED"
    metrics = json.load(open(os.path.join(run, "metrics.json")))
    for name, m in metrics.items():
        assert len(m["steps"]) == len(set(m["steps"])), name


@pytest.fixture(scope="module")
def completed_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("completed")
    proc = run_main([*SMALL_QMIX, "t_max=300", "test_interval=1", f"local_results_path={root / 'res'}"],
                    cwd=str(root))
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run,) = sacred_run_dirs(str(root / "res"))
    return run


def test_resuming_a_completed_run_says_so_and_writes_nothing(completed_run, tmp_path):
    before = _snapshot(completed_run)
    t_env = read_run(completed_run)["result"]["t_env"]
    proc = run_main(["--config=qmix", "--env-config=pistonball", "with", f"resume={completed_run}"], cwd=str(tmp_path))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 0 and len(lines) == 1, proc.stderr[-2000:]
    assert lines[0] == (f"decomarl: resume={completed_run}: the run COMPLETED at t_env {t_env} (t_max 300); "
                        f"nothing to do, nothing written (raise t_max to train on)"), lines[0]
    assert _snapshot(completed_run) == before
    assert os.listdir(tmp_path) == []


def test_resuming_with_other_config_files_names_both(completed_run, tmp_path):
    before = _snapshot(completed_run)
    proc = run_main(["--config=vdn", "--env-config=pistonball", "with", f"resume={completed_run}", "t_max=600"],
                    cwd=str(tmp_path))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr[-2000:]
    assert lines[0] == (f"decomarl: error: resume={completed_run}: the run started with --config=qmix "
                        f"--env-config=pistonball, this command gives --config=vdn --env-config=pistonball; a "
                        f"resumed run keeps its config (give the run's own)"), lines[0]
    assert _snapshot(completed_run) == before


def test_the_final_test_is_logged_once(completed_run):
    """A test after every round (test_interval 1): the final test is the last periodic one, logged once."""
    metrics = json.load(open(os.path.join(completed_run, "metrics.json")))
    for name, m in metrics.items():
        assert len(m["steps"]) == len(set(m["steps"])), (name, m["steps"])
    assert metrics["test_return_mean"]["values"][-1] == read_run(completed_run)["result"]["test_return_mean"]
