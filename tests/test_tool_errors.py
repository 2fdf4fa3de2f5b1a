"""The tools (decomarl.studies.plot, decomarl.studies.summarise, decomarl.studies.experiment) on bad input: one line and
exit code 2 for a binary or unreadable file and for a folder with no runs; plot and summarise
find the same runs at any depth (one search, ``utils.run_files.find_run_dirs``)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from decomarl.records.run_files import find_run_dirs

BINARY = bytes(range(256)) * 4


def _tool(tool: str, *args: str, cwd: str) -> tuple[int, list[str]]:
    """``python -m decomarl <tool> *args``: its exit code and stderr lines."""
    proc = subprocess.run([sys.executable, "-m", *tool.split(), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)
    return proc.returncode, proc.stderr.strip().splitlines()


def _run(folder, seed: int) -> str:
    os.makedirs(folder)
    json.dump({"seed": seed}, open(os.path.join(folder, "config.json"), "w"))
    json.dump({"status": "COMPLETED", "start_time": "2024-01-01T00:00:00", "stop_time": "2024-01-01T00:01:00"},
              open(os.path.join(folder, "run.json"), "w"))
    json.dump({"test_return_mean": {"steps": [0, 100], "values": [1.0, 2.0], "timestamps": ["", ""]}},
              open(os.path.join(folder, "metrics.json"), "w"))
    return str(folder)


@pytest.mark.parametrize("tool", ["decomarl summarise", "decomarl plot"])
def test_a_binary_metrics_file_is_one_line(tool, tmp_path):
    run = _run(tmp_path / "runs" / "1", 1)
    open(os.path.join(run, "metrics.json"), "wb").write(BINARY)
    extra = ["--out", str(tmp_path / "fig.png")] if tool == "decomarl plot" else []
    rc, lines = _tool(tool, str(tmp_path / "runs"), *extra, cwd=str(tmp_path))
    assert rc == 2 and len(lines) == 1, lines
    assert lines[0] == f"{tool}: error: {run}/metrics.json: not a text file (binary data at byte 128)", lines


@pytest.mark.parametrize("tool", ["decomarl summarise", "decomarl plot"])
def test_no_runs_found_is_one_line(tool, tmp_path):
    (tmp_path / "empty" / "deeper").mkdir(parents=True)
    extra = ["--out", str(tmp_path / "fig.png")] if tool == "decomarl plot" else []
    rc, lines = _tool(tool, str(tmp_path / "empty"), *extra, cwd=str(tmp_path))
    assert rc == 2 and lines == [f"{tool}: error: no runs found under {tmp_path / 'empty'} (no folder there holds a "
                                 f"metrics.json)"], lines


def test_a_binary_recipe_is_one_line(tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_bytes(BINARY)
    rc, lines = _tool("decomarl experiment", str(recipe), cwd=str(tmp_path))
    assert rc == 2 and lines == [f"decomarl experiment: error: {recipe}: not a text file (binary data at byte 128)"], \
        lines


def test_summarise_finds_runs_at_any_depth_as_plot_does(tmp_path, capsys):
    from decomarl.studies import summarise
    shallow = _run(tmp_path / "sacred" / "pistonball" / "qmix" / "1", 1)
    deep = _run(tmp_path / "sacred" / "pistonball_continuous" / "jad3" / "2", 2)
    assert find_run_dirs([str(tmp_path)]) == [shallow, deep]
    summarise.main([str(tmp_path)])
    rows = [ln.split()[0] for ln in capsys.readouterr().out.splitlines() if ln.startswith(str(tmp_path))]
    assert rows == [shallow, deep]
