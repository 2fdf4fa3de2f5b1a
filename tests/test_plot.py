"""decomarl.studies.plot on hand-written Sacred run dirs (the lines drawn are the runs' numbers) and the
IQM / stratified bootstrap of decomarl.studies.aggregate on hand-made scores."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from decomarl.studies import plot
from decomarl.studies.aggregate import iqm, stratified_bootstrap_ci

STEPS = [0, 1000, 2000, 3000]


def _run(root, env: str, alg: str, rid: int, values: list[float], steps: list[int] = STEPS,
         status: str = "COMPLETED", lengths: list[float] | None = None, **config) -> str:
    """A run dir as Sacred writes it: metrics.json (steps / timestamps / values), config.json, run.json."""
    d = os.path.join(str(root), "sacred", env, alg, str(rid))
    os.makedirs(d)
    metric = lambda vs: {"steps": steps, "timestamps": ["2026-12-13T10:00:00.000000"] * len(vs), "values": vs}
    metrics = {"test_return_mean": metric(values)}
    if lengths is not None:
        metrics["test_ep_length_mean"] = metric(lengths)
    with open(os.path.join(d, "metrics.json"), "w") as f:
        json.dump(metrics, f)
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump({"seed": rid, **config}, f)
    with open(os.path.join(d, "run.json"), "w") as f:
        json.dump({"status": status, "start_time": "2026-12-13T10:00:00.000000"}, f)
    return d


def _lines(ax, kind: str) -> dict[str, np.ndarray]:
    """``{gid suffix: xy data}`` of the Axes' lines whose gid is ``kind:...`` (run or mean)."""
    return {l.get_gid().split(":", 1)[1]: l.get_xydata() for l in ax.lines if l.get_gid().startswith(kind + ":")}


def _jad3_fixture(root) -> dict[str, list[list[float]]]:
    """Three 'individual' and two 'joint' JAD3 runs; returns their returns per actor_update."""
    vals = {"individual": [[0.0, 40.0, 80.0, 95.0], [10.0, 30.0, 90.0, 96.0], [-5.0, 20.0, 70.0, 94.0]],
            "joint": [[0.0, 10.0, 20.0, 90.0], [4.0, 12.0, 50.0, 92.0]]}
    rid = 0
    for update, runs in vals.items():
        for v in runs:
            rid += 1
            _run(root, "pistonball_continuous", "jad3", rid, v, lengths=[125 - x for x in v], actor_update=update,
                 env_args={"n_pistons": 15})
    return vals


def test_lines_are_the_runs_and_their_mean(tmp_path, capsys):
    vals = _jad3_fixture(tmp_path)
    runs = plot.load_runs([str(tmp_path / "sacred" / "pistonball_continuous")])
    fig = plot.build_figure(runs, ["config", "actor_update"], ["test_return_mean", "test_ep_length_mean"])
    ax_ret, ax_len = fig.axes[:2]
    assert (ax_ret.get_title(), ax_len.get_title()) == ("test_return_mean", "test_ep_length_mean")
    thin = _lines(ax_ret, "run")
    assert len(thin) == 5 and len(_lines(ax_len, "run")) == 5
    for d, xy in thin.items():
        with open(os.path.join(d, "metrics.json")) as f:
            logged = json.load(f)["test_return_mean"]
        np.testing.assert_array_equal(xy, np.column_stack([logged["steps"], logged["values"]]))
    means = _lines(ax_ret, "mean")
    assert set(means) == {"actor_update=individual", "actor_update=joint"}  # jad3 is shared: in the title
    assert "jad3" in fig._suptitle.get_text()
    for update, runs_vals in vals.items():
        np.testing.assert_allclose(means[f"actor_update={update}"], np.column_stack([STEPS, np.mean(runs_vals, 0)]))
    np.testing.assert_allclose(_lines(ax_len, "mean")["actor_update=joint"][:, 1], 125 - np.mean(vals["joint"], 0))
    # the std band of the first group spans mean ± std (numpy's ddof=0) over the runs
    band = ax_ret.collections[0].get_paths()[0].vertices[:, 1]
    ind = np.array(vals["individual"])
    assert band.min() == pytest.approx((ind.mean(0) - ind.std(0)).min())
    assert band.max() == pytest.approx((ind.mean(0) + ind.std(0)).max())
    assert "±1 std" in fig.legends[0].get_title().get_text()

    out = tmp_path / "figs" / "fig.png"
    out.parent.mkdir()
    assert plot.main([str(tmp_path), "--group-by", "config,actor_update", "--metric", "test_return_mean",
                      "test_ep_length_mean", "--out", str(out)]) == 0
    png, pdf = out.read_bytes(), (tmp_path / "figs" / "fig.pdf").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    assert pdf.startswith(b"%PDF") and len(pdf) > 5_000


def test_symlog_sets_only_the_named_metrics_axis(tmp_path):
    _jad3_fixture(tmp_path)
    runs = plot.load_runs([str(tmp_path)])
    fig = plot.build_figure(runs, ["actor_update"], ["test_return_mean", "test_ep_length_mean"],
                            symlog=["test_ep_length_mean"])
    assert [ax.get_yscale() for ax in fig.axes[:2]] == ["linear", "symlog"]
    assert fig.axes[1].yaxis.get_transform().linthresh == 1.0


def test_mean_of_runs_of_different_lengths_is_over_the_steps_all_of_them_reach(tmp_path):
    long = _run(tmp_path, "pistonball", "qmix", 1, [0.0, 10.0, 20.0, 30.0, 40.0], steps=[0, 1000, 2000, 3000, 4000])
    _run(tmp_path, "pistonball", "qmix", 2, [6.0, 50.0, 60.0], steps=[0, 1500, 2500])  # logged off long's steps
    fig = plot.build_figure(plot.load_runs([str(tmp_path)]), ["config"], ["test_return_mean"], band="ci", reps=500)
    (mean,) = _lines(fig.axes[0], "mean").values()
    at = dict(map(tuple, mean))
    assert sorted(at) == [0, 1000, 1500, 2000, 2500]  # not past the shorter run's last step
    assert at[0] == pytest.approx(3.0)
    assert at[1000] == pytest.approx((10.0 + np.interp(1000, [0, 1500], [6.0, 50.0])) / 2)
    assert at[1500] == pytest.approx((15.0 + 50.0) / 2)
    assert at[2500] == pytest.approx((25.0 + 60.0) / 2)
    assert len(_lines(fig.axes[0], "run")) == 2 and long in _lines(fig.axes[0], "run")
    assert "bootstrap CI" in fig.legends[0].get_title().get_text()


def test_groups_by_config_env_and_config_keys(tmp_path):
    _run(tmp_path, "pistonball_continuous", "jad3", 1, [1.0] * 4, actor_update="individual", env_args={"n_pistons": 15})
    _run(tmp_path, "pistonball_continuous", "jad3", 2, [3.0] * 4, actor_update="joint", env_args={"n_pistons": 15})
    _run(tmp_path, "pistonball_continuous", "facmac", 1, [5.0] * 4, env_args={"n_pistons": 15})
    _run(tmp_path, "pistonball_continuous", "facmac", 2, [7.0] * 4, env_args={"n_pistons": 15})
    _run(tmp_path, "pistonball", "qmix", 1, [9.0] * 4, env_args={"n_pistons": 10})
    runs = plot.load_runs([str(tmp_path)])

    def means(keys):
        fig = plot.build_figure(runs, keys, ["test_return_mean"], band="none")
        return {label: xy[0, 1] for label, xy in _lines(fig.axes[0], "mean").items()}

    assert means(["config"]) == {"jad3": 2.0, "facmac": 6.0, "qmix": 9.0}
    assert means(["env"]) == {"pistonball_continuous": 4.0, "pistonball": 9.0}
    assert means(["actor_update"]) == {"actor_update=individual": 1.0, "actor_update=joint": 3.0,
                                       "actor_update=(unset)": 7.0}
    assert means(["env_args.n_pistons"]) == {"env_args.n_pistons=15": 4.0, "env_args.n_pistons=10": 9.0}
    assert means(["config", "actor_update"]) == {"jad3, actor_update=individual": 1.0,
                                                 "jad3, actor_update=joint": 3.0,
                                                 "facmac": 6.0, "qmix": 9.0}  # a key a method lacks: not in its label


def test_runs_not_completed_are_left_out_unless_asked(tmp_path, capsys):
    ok = _run(tmp_path, "pistonball", "qmix", 1, [1.0] * 4)
    failed = _run(tmp_path, "pistonball", "qmix", 2, [2.0] * 4, status="FAILED")
    interrupted = _run(tmp_path, "pistonball", "qmix", 3, [3.0] * 4, status="INTERRUPTED")
    live = _run(tmp_path, "pistonball", "qmix", 10, [4.0] * 4, status="RUNNING")
    runs = plot.load_runs([str(tmp_path)])
    assert [r.path for r in runs] == [ok]
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3
    for path, status in ((failed, "FAILED"), (interrupted, "INTERRUPTED"), (live, "RUNNING")):
        assert any(path in line and status in line for line in err)
    everything = plot.load_runs([str(tmp_path)], include_partial=True)
    assert [r.path for r in everything] == [ok, failed, interrupted, live]  # numeric id order: 10 last
    fig = plot.build_figure(everything, ["config"], ["test_return_mean"])
    assert len(_lines(fig.axes[0], "run")) == 4
    assert _lines(fig.axes[0], "mean")["qmix"][0, 1] == pytest.approx(2.5)


def test_aggregate_panel_is_the_iqm_of_final_scores_with_its_bootstrap_ci(tmp_path, capsys):
    finals = {"individual": [90.0, 95.0, 96.0, 20.0, 94.0], "joint": [80.0, 85.0, 88.0, 86.0]}
    rid = 0
    for update, fs in finals.items():
        for final in fs:
            rid += 1
            _run(tmp_path, "pistonball_continuous", "jad3", rid, [0.0, 50.0, final - 2.0, final], actor_update=update)
    runs = plot.load_runs([str(tmp_path)])
    fig = plot.build_figure(runs, ["actor_update"], ["test_return_mean"], aggregate=True, reps=1000, seed=3)
    agg = fig.axes[1]
    assert [t.get_text() for t in agg.get_yticklabels()] == ["actor_update=individual", "actor_update=joint"]
    for bar, update in zip(agg.patches, finals):
        ci = stratified_bootstrap_ci([finals[update]], iqm, reps=1000, seed=3)
        assert (bar.get_x(), bar.get_x() + bar.get_width()) == pytest.approx((ci.low, ci.high))
        assert ci.low <= ci.point <= ci.high
    ticks = [seg[0, 0] for seg in agg.collections[0].get_segments() + agg.collections[1].get_segments()]
    assert ticks == pytest.approx([np.mean([90.0, 94.0, 95.0]), np.mean([85.0, 86.0])])  # IQM of 5 cuts 1 each end

    last2 = plot.build_figure(runs, ["actor_update"], ["test_return_mean"], aggregate=True, last_n=2, reps=200)
    point = last2.axes[1].collections[1].get_segments()[0][0, 0]  # joint: mean of each run's last 2 values
    assert point == pytest.approx(iqm([f - 1.0 for f in finals["joint"]]))

    assert plot.main([str(tmp_path), "--group-by", "actor_update", "--aggregate", "--reps", "1000", "--seed", "3",
                      "--out", str(tmp_path / "agg.png")]) == 0
    table = capsys.readouterr().out
    assert f"{np.mean([90.0, 94.0, 95.0]):.2f}" in table and "actor_update=joint" in table


def test_iqm_matches_known_values_and_scipy():
    from scipy import stats
    assert iqm(np.arange(1, 9)) == 4.5
    assert iqm([8, 1, 7, 2, 6, 3, 5, 4]) == 4.5
    assert iqm([1, 2, 3, 4, 100]) == 3.0  # int(0.25 * 5) = 1 cut from each end
    assert iqm([42.0]) == 42.0
    rng = np.random.default_rng(0)
    for n in (3, 4, 7, 10, 33):
        x = rng.normal(size=(4, n))
        np.testing.assert_allclose(iqm(x, axis=1), stats.trim_mean(x, 0.25, axis=1))
        assert iqm(x) == pytest.approx(stats.trim_mean(x.ravel(), 0.25))
    with pytest.raises(ValueError):
        iqm([])
    with pytest.raises(ValueError):
        iqm([1.0, np.nan])


def test_stratified_bootstrap_ci_contains_the_iqm_and_is_seeded():
    scores = np.arange(1, 9, dtype=float)
    ci = stratified_bootstrap_ci([scores], iqm, reps=2000, seed=0)
    assert ci.point == 4.5 and ci.low < 4.5 < ci.high
    assert 1.0 <= ci.low and ci.high <= 8.0
    assert stratified_bootstrap_ci([scores], iqm, reps=2000, seed=0) == ci
    assert stratified_bootstrap_ci([scores], iqm, reps=2000, seed=1) != ci
    # each stratum keeps its size in every resample: 4 zeros and 4 tens always have IQM 5
    fixed = stratified_bootstrap_ci([[0.0] * 4, [10.0] * 4], iqm, reps=500, seed=0)
    assert (fixed.point, fixed.low, fixed.high) == (5.0, 5.0, 5.0)
    # the mean's percentile CI of a large normal sample is close to mean ± 1.96 sd / sqrt(n)
    x = np.random.default_rng(1).normal(3.0, 2.0, size=400)
    m = stratified_bootstrap_ci([x], np.mean, reps=4000, seed=0)
    half = 1.96 * x.std() / np.sqrt(x.size)
    assert m.point == pytest.approx(x.mean())
    assert (m.high - m.low) / 2 == pytest.approx(half, rel=0.1)
    with pytest.raises(ValueError):
        stratified_bootstrap_ci([[1.0], []])


@pytest.mark.parametrize("args, words", [
    (["{empty}"], ["no runs found", "{empty}"]),
    (["{root}/nope"], ["nope", "no such run"]),
    (["{root}", "--metric", "test_return_mena"], ["test_return_mena", "available", "test_return_mean"]),
    (["{root}", "--group-by", "config,env_args.nope"], ["env_args.nope", "config.json"]),
    (["{root}", "--out", "{root}/missing/fig.png"], ["--out", "missing", "does not exist"]),
    (["{root}", "--out", "{root}/adir.png"], ["--out", "cannot write", "adir.png"]),
    (["{root}", "--out", "{root}/fig.jpg"], ["--out", "fig.jpg", ".png"]),
    (["{root}", "--last-n", "0", "--aggregate"], ["--last-n", "0"]),
    (["{root}", "--symlog", "q_taken_mean"], ["--symlog q_taken_mean", "--metric"]),
    (["{failed}"], ["no runs to plot", "--include-partial"]),
])
def test_bad_input_gives_one_line_and_exit_code_2(tmp_path, capsys, args, words):
    root, empty, failed = tmp_path / "runs", tmp_path / "empty", tmp_path / "failed"
    _run(root, "pistonball", "qmix", 1, [1.0] * 4)
    _run(failed, "pistonball", "qmix", 1, [1.0] * 4, status="FAILED")
    empty.mkdir()
    (root / "adir.png").mkdir()
    fill = {"root": str(root), "empty": str(empty), "failed": str(failed)}
    argv = [a.format(**fill) for a in args]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "fig.png")]
    assert plot.main(argv) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(lines) == 1 and lines[0].startswith("decomarl plot: error: ")
    for w in words:
        assert w.format(**fill) in lines[0]
    assert not (tmp_path / "fig.png").exists()


def test_command_line_module(tmp_path):
    _run(tmp_path, "pistonball", "qmix", 1, [1.0, 2.0, 3.0, 4.0])
    cmd = [sys.executable, "-m", "decomarl.studies.plot", str(tmp_path), "--out", str(tmp_path / "fig.png")]
    ok = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "fig.png").stat().st_size > 0 and (tmp_path / "fig.pdf").stat().st_size > 0
    bad = subprocess.run([*cmd, "--metric", "nope"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0
    assert "--metric nope" in bad.stderr and "Traceback" not in bad.stderr
