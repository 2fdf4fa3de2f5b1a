"""``observers=[file,wandb]`` in offline mode: a tiny real run and its resume, read back from the
``.wandb`` transaction logs with wandb's own reader (``wandb leet inspect --json``)."""
from __future__ import annotations

import glob
import json
import os
import subprocess
import sys

import pytest

from conftest import read_metrics, sacred_run_dirs

pytest.importorskip("wandb")

RUN = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3", "t_max=200",
       "test_nepisode=1", "use_tqdm=False", "use_tensorboard=False", "log_interval=50"]
RESUME = ["t_max=500", "test_interval=100"]  # the resumed run tests at new steps, logging new points
WANDB = os.path.join(os.path.dirname(sys.executable), "wandb")


def read_log(path: str) -> list[dict]:
    """The records of one ``.wandb`` file, as wandb's reader prints them (one JSON object a line)."""
    out = subprocess.run([WANDB, "leet", "inspect", "--json", path], capture_output=True, text=True,
                         check=True, timeout=120).stdout
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def history(records: list[dict]) -> dict[str, dict[int, float]]:
    """metric -> {t_env: value} from the history rows (W&B's own ``_`` keys left out)."""
    out: dict[str, dict[int, float]] = {}
    for r in records:
        if r["type"] == "history":
            item = r["history"]["item"]
            for k, v in item.items():
                if not k.startswith("_") and k != "t_env":
                    assert int(item["t_env"]) not in out.setdefault(k, {}), f"{k} at {item['t_env']} twice"
                    out[k][int(item["t_env"])] = float(v)
    return out


def run_record(records: list[dict]) -> dict:
    (run,) = [r["run"] for r in records if r["type"] == "run"]
    return run


def test_wandb_offline_run_holds_the_config_and_every_scalar_and_resume_continues_it(tmp_path, monkeypatch, capsys):
    from decomarl.main import main
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("WANDB_SILENT", "true")
    results = tmp_path / "res"
    args = ["main.py", *RUN, f"local_results_path={results}", "observers=[file,wandb]",
            "wandb_project=decomarl-test", "wandb_group=study-a"]
    assert main(args) == 0, capsys.readouterr().err[-3000:]
    (run_dir,) = sacred_run_dirs(str(results))
    with open(os.path.join(run_dir, "wandb.json")) as f:
        state = json.load(f)
    (log,) = glob.glob(os.path.join(run_dir, "wandb", "offline-run-*", f"run-{state['id']}.wandb"))
    records = read_log(log)
    run = run_record(records)
    assert run["run_id"] == state["id"] and run["project"] == "decomarl-test" and run["run_group"] == "study-a"
    with open(os.path.join(run_dir, "config.json")) as f:
        config = json.load(f)
    got = {k: v for k, v in run["config"]["update"].items() if k != "_wandb"}
    assert got == json.loads(json.dumps(config)), "the W&B config is the run's config"
    metrics = read_metrics(run_dir)
    assert {"return_mean", "test_return_mean", "env_steps_per_s"} <= set(metrics)  # train, test and speed scalars
    want = {k: dict(zip(map(int, m["steps"]), map(float, m["values"]))) for k, m in metrics.items()}
    first = history(records)
    assert first.keys() == want.keys()
    for k in want:
        assert first[k] == pytest.approx(want[k], rel=1e-6), k

    assert main([*args, *RESUME, f"resume={run_dir}"]) == 0, capsys.readouterr().err[-3000:]
    logs = sorted(glob.glob(os.path.join(run_dir, "wandb", "offline-run-*", "*.wandb")))
    assert len(logs) == 2 and all(os.path.basename(p) == f"run-{state['id']}.wandb" for p in logs)
    second = read_log(next(p for p in logs if p != log))
    assert run_record(second)["run_id"] == state["id"], "the resume continues the same W&B run"
    more = history(second)
    assert more and all(min(s) > max(first[k]) for k, s in more.items() if k in first), \
        "the resumed run sends only points after those already sent"
    metrics = read_metrics(run_dir)
    union = {k: {**first.get(k, {}), **more.get(k, {})} for k in set(first) | set(more)}
    assert union.keys() == metrics.keys()
    for k, m in metrics.items():
        assert union[k] == pytest.approx(dict(zip(map(int, m["steps"]), map(float, m["values"]))), rel=1e-6), k
    assert max(union["test_return_mean"]) >= 400


@pytest.mark.parametrize("case", ["bad_mode", "no_package"])
def test_wandb_bad_input_is_one_line_and_no_run_dir(case, tmp_path, monkeypatch, capsys):
    from decomarl.main import main
    monkeypatch.chdir(tmp_path)
    extra, needles = ["wandb_mode=cloud"], ["wandb_mode", "'offline'", "cloud"]
    if case == "no_package":
        monkeypatch.setitem(sys.modules, "wandb", None)  # import wandb fails as if not installed
        monkeypatch.delitem(sys.modules, "decomarl.records.wandb_records", raising=False)
        extra, needles = [], ["observers", "'wandb' needs wandb", "decomarl[wandb]"]
    rc = main(["main.py", *RUN, f"local_results_path={tmp_path / 'res'}", "observers=[file,wandb]", *extra])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and all(n in lines[0] for n in needles), lines
    assert os.listdir(tmp_path) == []
