"""decomarl.studies.summarise on runs that did not simply complete: statuses, resumes, and means that leave
killed runs' partial numbers out unless asked."""
from __future__ import annotations

import json
import os

import pytest

from decomarl.studies import summarise


def _run(root, rid: int, status: str, values: list[float], run_extra: dict | None = None) -> str:
    d = os.path.join(root, str(rid))
    os.makedirs(d)
    steps = [5000 * i for i in range(len(values))]
    with open(os.path.join(d, "metrics.json"), "w") as f:
        json.dump({"test_return_mean": {"steps": steps, "values": values}}, f)
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump({"seed": rid}, f)
    run = {"status": status, "start_time": "2026-12-13T10:00:00.000000", "stop_time": "2026-12-13T10:10:00.000000"}
    with open(os.path.join(d, "run.json"), "w") as f:
        json.dump({**run, **(run_extra or {})}, f)
    return d


def _mean_row(out: str) -> list[str]:
    return next(line.split() for line in out.splitlines() if line.startswith("mean of"))


def test_means_leave_out_runs_that_did_not_complete_unless_asked(tmp_path, capsys):
    _run(tmp_path, 1, "COMPLETED", [0.0, 90.0])
    _run(tmp_path, 2, "INTERRUPTED", [0.0, 10.0])
    _run(tmp_path, 3, "FAILED", [0.0, 20.0])
    _run(tmp_path, 4, "RUNNING", [0.0, 30.0])
    summarise.main([str(tmp_path)])
    out = capsys.readouterr().out
    assert _mean_row(out)[:4] == ["mean", "of", "1", "90.00"]
    assert "3 run(s) not COMPLETED are left out" in out
    for status in ("COMPLETED", "INTERRUPTED", "FAILED", "RUNNING"):
        assert status in out
    summarise.main([str(tmp_path), "--include-partial"])
    out = capsys.readouterr().out
    assert _mean_row(out)[:4] == ["mean", "of", "4", "37.50"]  # (90 + 10 + 20 + 30) / 4
    assert "left out" not in out


def test_a_resumed_run_shows_its_resumes_and_its_running_time_only(tmp_path, capsys):
    # ran 10:00-10:02, killed; resumed at 10:07, ran to 10:10: 5 minutes of running, not 10
    d = _run(tmp_path, 1, "COMPLETED", [0.0, 95.0],
             {"resumes": [{"time": "2026-12-13T10:07:00.000000", "after_status": "INTERRUPTED",
                           "stopped": "2026-12-13T10:02:00.000000"}]})
    row = summarise.summarise_run(d, thresholds=(90.0,))
    assert row["wall_s"] == pytest.approx(300.0) and row["resumes"] == 1
    assert summarise.status_label(row) == "COMPLETED +1 resume"
    summarise.main([str(tmp_path)])
    assert "COMPLETED +1 resume" in capsys.readouterr().out
