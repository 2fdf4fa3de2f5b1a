"""``--backend slurm`` on a real one-node Slurm cluster (tests/servers.py): a two-seed job array,
and runs that outlive their allocation (``--time 1``), are stopped with a checkpoint before the
limit, requeued and continued in the same run dir until their whole budget is done."""
from __future__ import annotations

import itertools
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import read_metrics, read_run, sacred_run_dirs

pytestmark = pytest.mark.slow  # a one-node Slurm cluster and sweeps on it

pytest_plugins = ["servers"]  # the slurm_cluster fixture

TINY = ["env_args.n_pistons=3", "batch_size=2", "test_nepisode=2", "use_tensorboard=False"]

# A Pistonball that steps at most SLOW steps a second in a job's first allocation (Slurm's
# SLURM_RESTART_COUNT is 0 there) and at full speed after a requeue: a run of t_max steps then
# cannot end within its first 1-minute allocation however fast the machine is, and the test
# does not wait for several more.
PACED_ENV = textwrap.dedent('''
    import os
    import time

    from decomarl.envs.pistonball import PistonballEnv
    from decomarl.registry import envs

    SLOW = 20.0


    @envs.register("paced_pistonball")
    class PacedPistonball(PistonballEnv):
        def step(self, actions):
            if os.environ.get("SLURM_RESTART_COUNT", "0") == "0":
                now = time.monotonic()
                self._next = max(getattr(self, "_next", now), now) + 1.0 / SLOW
                time.sleep(max(0.0, self._next - now))
            return super().step(actions)
''')


def _config(run_dir: str) -> dict:
    return json.loads(Path(run_dir, "config.json").read_text())


def _sweep(args: list[str], cwd, env: dict[str, str], timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "decomarl.studies.sweep", *args], cwd=str(cwd), capture_output=True,
                          text=True, check=False, timeout=timeout, env={**os.environ, **env})


def test_two_seeds_run_as_one_job_array(slurm_cluster, tmp_path):
    res = tmp_path / "res"
    proc = _sweep(["--config=qmix", "--env-config=pistonball", "--seeds", "1", "2", "--backend", "slurm",
                   "--partition", slurm_cluster.partition, "--time", "10", "--array-parallelism", "2",
                   "with", *TINY, "t_max=300", "test_interval=300", "log_interval=300", f"local_results_path={res}"],
                  tmp_path, slurm_cluster.env, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    array = re.search(r"submitted Slurm job (\d+) \(2 runs\)", proc.stdout).group(1)
    tasks = sorted(re.findall(rf"array {array}_(\d)\)", proc.stdout))
    assert tasks == ["0", "1"], proc.stdout  # each seed one task of the same array
    runs = sacred_run_dirs(str(res))
    assert len(runs) == 2
    assert sorted(_config(r)["seed"] for r in runs) == [1, 2]
    for r in runs:
        assert read_run(r)["status"] == "COMPLETED"
        assert max(read_metrics(r)["test_return_mean"]["steps"]) >= 300
    assert "all 2 runs COMPLETED" in proc.stdout


@pytest.mark.parametrize("per_job", [1, 2], ids=["one_seed_per_job", "two_seeds_per_job"])
def test_time_limit_requeues_and_continues_the_same_run(per_job, slurm_cluster, tmp_path):
    """A 1-minute allocation, SIGUSR2 10 s before it: each run is stopped with a checkpoint,
    requeued (SLURM_RESTART_COUNT goes up) and resumed in place until t_max; one run per seed.
    Two seeds per job: the job runs both at once (``seeds_parallel=2``), and each requeue resumes both."""
    plugin = tmp_path / "plugins"
    plugin.mkdir()
    (plugin / "paced_env.py").write_text(PACED_ENV)
    # 75 s of training at 20 steps/s (each seed its own process): more than one allocation
    res, t_max, interval = tmp_path / "res", 1500, 500
    env = {**slurm_cluster.env, "PYTHONPATH": os.pathsep.join([str(plugin), os.environ.get("PYTHONPATH", "")])}
    proc = _sweep(["--config=qmix", "--env-config=pistonball", "--seeds", "1", "2", "--backend", "slurm",
                   "--time", "1", "--signal-delay", "10", "--max-requeues", "6", "--seeds-per-job", str(per_job),
                   "with", *TINY, "env=paced_pistonball", "plugins=paced_env", f"t_max={t_max}",
                   f"test_interval={interval}", f"log_interval={interval}", "save_model_interval=100000",
                   f"seeds_parallel={per_job}",
                   f"local_results_path={res}"], tmp_path, env, timeout=900)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-5000:]
    by_seed = {_config(r)["seed"]: r for r in sacred_run_dirs(str(res))}
    assert sorted(by_seed) == [1, 2] and len(sacred_run_dirs(str(res))) == 2  # one run record per seed
    for seed, run in sorted(by_seed.items()):
        (log,) = (res / "sweeps").glob(f"*_s{seed}.log" if per_job == 1 else "*_s1-2.log")
        record = read_run(run)
        assert record["status"] == "COMPLETED"
        assert len(record["resumes"]) >= 1 and record["resumes"][0]["after_status"] == "INTERRUPTED"
        steps = read_metrics(run)["test_return_mean"]["steps"]
        assert steps[0] == 0 and steps[-1] >= t_max and steps == sorted(set(steps))  # the whole budget, once
        assert all(b - a <= interval + 125 for a, b in itertools.pairwise(steps))  # no test missing across a requeue
        text = log.read_text()
        label = "" if per_job == 1 else rf"\[seed {seed}\] "
        stopped = [int(t) for t in re.findall(rf"{label}decomarl: interrupted: stopped by SIGTERM at t_env (\d+)", text)]
        restarts = re.findall(r"SLURM_RESTART_COUNT=(\d+)", text)
        assert len(stopped) == len(record["resumes"]) and restarts == [str(i) for i in range(len(restarts))]
        assert f"resuming {run} in place" in text if per_job == 1 else \
            f"resuming {by_seed[1]}, {by_seed[2]} in place" in text
        cout = Path(run, "cout.txt").read_text()
        resumed_at = [int(t) for t in re.findall(r"loaded checkpoint .* \(t_env (\d+)\)", cout)]
        assert resumed_at == stopped  # each allocation went on from where the last one stopped
        for line in text.splitlines():  # the requeue story, for the record (pytest -s shows it)
            if line.startswith(("decomarl sweep:", "decomarl: interrupted")):
                print(line)
        print(f"{run}: resumed at t_env {resumed_at}, test steps up to {steps[-1]}")
