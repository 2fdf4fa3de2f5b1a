"""``--backend ray`` on a real two-node Ray cluster (tests/servers.py): a two-seed sweep, one run
per node (each node has one CPU and each run holds one), each run a subprocess of src/main.py."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import read_metrics, read_run, sacred_run_dirs

pytestmark = pytest.mark.slow  # a two-node Ray cluster and sweeps on it

pytest_plugins = ["servers"]  # the ray_cluster fixture


def _config(run_dir: str) -> dict:
    return json.loads(Path(run_dir, "config.json").read_text())


def test_two_seeds_on_two_nodes(ray_cluster, tmp_path):
    res = tmp_path / "res"
    proc = subprocess.run(
        [sys.executable, "-m", "decomarl.studies.sweep", "--config=qmix", "--env-config=pistonball", "--seeds", "1", "2",
         "--backend", "ray", "--address", ray_cluster.address, "--num-cpus-per-run", "1",
         "with", "env_args.n_pistons=3", "batch_size=2", "test_nepisode=2", "t_max=300", "test_interval=300",
         "log_interval=300", "use_tensorboard=False", f"local_results_path={res}"],
        cwd=str(tmp_path), capture_output=True, text=True, check=False, timeout=300,
        env={**os.environ, **ray_cluster.env})
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    nodes = re.findall(r"seed (\d): COMPLETED, after \d+ s on Ray node ([\d.]+)", proc.stdout)
    assert sorted(n for _, n in nodes) == sorted(ray_cluster.nodes), proc.stdout  # one run on each node
    runs = sacred_run_dirs(str(res))
    assert sorted(_config(r)["seed"] for r in runs) == [1, 2]
    for r in runs:
        assert read_run(r)["status"] == "COMPLETED"
        assert max(read_metrics(r)["test_return_mean"]["steps"]) >= 300
    assert len(list((res / "sweeps").glob("*.log"))) == 2
