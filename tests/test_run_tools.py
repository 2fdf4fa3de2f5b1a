"""The run tools on hand-made inputs: decomarl.studies.summarise (the numbers a researcher reads off) and sweep log names."""
from __future__ import annotations

import json
import os

import pytest

from decomarl.studies import summarise


def _run(root, rid: int, seed: int, update: str, steps: list[int], values: list[float], wall_s: int) -> str:
    d = os.path.join(root, str(rid))
    os.makedirs(d)
    with open(os.path.join(d, "metrics.json"), "w") as f:
        json.dump({"test_return_mean": {"steps": steps, "values": values}}, f)
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump({"seed": seed, "actor_update": update, "env_args": {"n_pistons": 15}}, f)
    with open(os.path.join(d, "run.json"), "w") as f:
        json.dump({"status": "COMPLETED", "start_time": "2026-12-13T10:00:00.000000",
                   "stop_time": f"2026-12-13T10:{wall_s // 60:02d}:{wall_s % 60:02d}.000000"}, f)
    return d


def test_summarise_run_reads_final_best_first_reach_and_wall(tmp_path):
    d = _run(tmp_path, 1, 7, "individual", [0, 5000, 10000, 15000], [-15.0, 91.0, 95.5, 80.0], 125)
    r = summarise.summarise_run(d, thresholds=(90.0, 95.0, 99.0))
    assert (r["seed"], r["final"], r["best"], r["first_reach"], r["t_env"]) == (7, 80.0, 95.5, (5000, 10000, None), 15000)
    assert r["last5"] == pytest.approx((-15.0 + 91.0 + 95.5 + 80.0) / 4)
    assert r["wall_s"] == pytest.approx(125.0)
    assert summarise.summarise_run(d)["first_reach"] == (5000,)  # the default threshold, 90


def test_several_thresholds_give_a_column_each_and_their_counts(tmp_path, capsys):
    _run(tmp_path, 1, 1, "individual", [0, 5000, 10000], [10.0, 210.0, 450.0], 60)
    _run(tmp_path, 2, 2, "individual", [0, 5000, 10000], [30.0, 150.0, 220.0], 60)
    summarise.main([str(tmp_path), "--threshold", "200", "400", "--markdown"])
    md = capsys.readouterr().out.splitlines()
    assert md[0] == "| run | seed | status | final | last5 | best | first>=200 | first>=400 | t_env | wall_s |"
    assert md[2].endswith("| 450.00 | 5000 | 10000 | 10000 | 60 |")
    assert md[3].endswith("| 220.00 | 10000 | - | 10000 | 60 |")
    assert md[4].startswith("| mean of 2 |") and "| 2/2 | 1/2 |" in md[4]


def test_group_by_splits_runs_of_one_folder(tmp_path, capsys):
    _run(tmp_path, 1, 1, "individual", [0, 5000], [10.0, 90.0], 60)
    _run(tmp_path, 2, 1, "joint", [0, 5000], [20.0, 40.0], 120)
    _run(tmp_path, 3, 2, "individual", [0, 5000], [30.0, 70.0], 180)
    summarise.main([str(tmp_path), "--group-by", "actor_update"])
    means = [line.split() for line in capsys.readouterr().out.splitlines() if line.startswith("mean of")]
    # "mean of N <group> final last5 best wall"
    assert means[0][:4] == ["mean", "of", "2", "individual"] and float(means[0][4]) == pytest.approx(80.0)
    assert float(means[0][-1]) == pytest.approx(120.0)
    assert means[1][:4] == ["mean", "of", "1", "joint"] and float(means[1][4]) == pytest.approx(40.0)
    summarise.main([str(tmp_path), "--group-by", "actor_update", "--markdown"])
    md = capsys.readouterr().out.splitlines()
    assert md[0] == "| run | actor_update | seed | status | final | last5 | best | first>=90 | t_env | wall_s |"
    assert "| mean of 2 | individual |  |  | 80.00 | 50.00 | 80.00 | 1/2 |  | 120 |" in md
    # ddof 0: finals 90 and 70, last5 50 and 50, walls 60 and 180
    assert "| std of 2 | individual |  |  | 10.00 | 0.00 | 10.00 |  |  | 60 |" in md


def test_group_by_unknown_key_names_it(tmp_path):
    _run(tmp_path, 1, 1, "individual", [0], [1.0], 1)
    with pytest.raises(SystemExit, match="--group-by env_args.nope: not in any run"):
        summarise.main([str(tmp_path), "--group-by", "env_args.nope"])


def test_group_by_a_key_older_runs_predate_shows_unset_and_last_metric_columns(tmp_path, capsys):
    _run(tmp_path, 1, 1, "individual", [0, 5000], [10.0, 90.0], 60)
    new = _run(tmp_path, 2, 1, "individual", [0, 5000], [20.0, 40.0], 60)
    cfg = json.load(open(os.path.join(new, "config.json")))
    json.dump({**cfg, "actor_preact_reg": 0.001}, open(os.path.join(new, "config.json"), "w"))
    metrics = json.load(open(os.path.join(new, "metrics.json")))
    json.dump({**metrics, "actor_saturated": {"steps": [0, 5000], "values": [0.5, 0.25]}},
              open(os.path.join(new, "metrics.json"), "w"))
    summarise.main([str(tmp_path), "--group-by", "actor_preact_reg", "--last", "actor_saturated", "--markdown"])
    md = capsys.readouterr().out.splitlines()
    assert md[0].endswith("| wall_s | actor_saturated |")
    assert md[2].startswith(f"| {tmp_path}/1 | (unset) |") and md[2].endswith("| 60 | - |")
    assert md[3].startswith(f"| {tmp_path}/2 | 0.001 |") and md[3].endswith("| 60 | 0.25 |")
    with pytest.raises(SystemExit, match="--last nope"):
        summarise.main([str(tmp_path), "--last", "nope"])


def test_a_half_written_metrics_file_is_skipped_by_name_not_a_crash(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(summarise.time, "sleep", lambda s: None)
    _run(tmp_path, 1, 1, "individual", [0, 5000], [10.0, 90.0], 60)
    live = _run(tmp_path, 2, 2, "individual", [0, 5000], [20.0, 40.0], 60)
    with open(os.path.join(live, "metrics.json"), "w") as f:
        f.write('{"test_return_mean": {"steps": [0, 50')  # Sacred caught mid-write
    summarise.main([str(tmp_path)])
    out, err = capsys.readouterr()
    assert os.path.join(live, "metrics.json") in err and "skipped" in err
    assert [line.split()[:4] for line in out.splitlines() if line.startswith("mean of")] == [["mean", "of", "1", "90.00"]]


def test_read_json_retries_until_the_writer_finishes(tmp_path, monkeypatch):
    path = tmp_path / "metrics.json"
    path.write_text('{"a": [1,')
    calls = []

    def finish_writing(s):
        calls.append(s)
        path.write_text('{"a": [1, 2]}')

    monkeypatch.setattr(summarise.time, "sleep", finish_writing)
    assert summarise.read_json(str(path)) == {"a": [1, 2]} and len(calls) == 1


def test_sweep_log_names_say_the_overrides_and_never_overwrite(tmp_path):
    from decomarl.studies.sweep import log_path

    a = log_path(str(tmp_path), "pistonball_continuous", "jad3", ["actor_update=joint", "local_results_path=x"], (1,))
    assert os.path.basename(a) == "pistonball_continuous_jad3_actor_update=joint_s1.log"
    assert os.path.basename(log_path(str(tmp_path), "pistonball_continuous", "jad3", [], (1,))) == \
        "pistonball_continuous_jad3_s1.log"
    assert os.path.basename(log_path(str(tmp_path), "pistonball_continuous", "jad3", [], (1, 2, 3))) == \
        "pistonball_continuous_jad3_s1-2-3.log"
    open(a, "w").close()
    assert log_path(str(tmp_path), "pistonball_continuous", "jad3", ["actor_update=joint"], (1,)) == a + ".1"
