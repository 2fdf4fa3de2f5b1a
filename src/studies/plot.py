"""Plot Sacred runs as thesis-style learning curves: ``python -m decomarl plot results/sacred/pistonball_continuous
--group-by config,actor_update --metric test_return_mean --out fig.png``.

Writes ``fig.png`` and ``fig.pdf``. Paths are run dirs or folders searched recursively for them
(``results/sacred/<env>/<alg>/<id>/`` holds run.json, config.json, metrics.json). Runs are split
into groups by ``--group-by`` keys: ``config`` (the ``<alg>`` folder), ``env`` (the ``<env>``
folder) or any config.json key, dotted for nested ones (``env_args.n_pistons``); a key a run lacks
is ``(unset)`` (left out of the legend label when other groups have it). Each ``--metric`` gets a subplot, all groups on shared axes, one colour per
group: every run thin, the group mean bold with a band (``--band std``: ±1 standard deviation over
runs, numpy's ddof=0; ``ci``: a 95% bootstrap CI of the mean; the legend says which), x in env
steps. Runs log at slightly different steps, so each run is linearly interpolated on the union of
its group's logged steps, only between its own first and last step (never extrapolated), and the
mean and band are drawn over the steps every run of the group covers (runs ending a few steps apart
would otherwise end the mean in a jump to the longest run's last value). Runs whose run.json status is not COMPLETED are left out
(listed on stderr) unless ``--include-partial``. ``--aggregate`` adds, per metric, the
interquartile mean (IQM) of each run's mean over its last ``--last-n`` logged values, with a 95%
stratified-bootstrap CI (strata: the envs of a group; fixed ``--seed``), drawn rliable-style and
printed as a table. Bad input ends with one line on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from decomarl.studies.summarise import UNSET, config_value
from decomarl.records.run_files import RunBeingWritten, RunFileError, read_json, require_runs
from decomarl.studies.aggregate import Interval, iqm, stratified_bootstrap_ci

PROG = "decomarl plot"
FOLDER_KEYS = ("config", "env")  # group-by keys read from the run dir's path, not from config.json
BAND_TEXT = {"std": "band: ±1 std over runs", "ci": "band: 95% bootstrap CI of the mean",
             "none": "no band"}


class PlotError(Exception):
    """Bad input for the plot: the message is one line naming what to fix."""


@dataclass
class Run:
    """One Sacred run dir, read."""

    path: str
    env: str
    alg: str
    status: str
    config: dict[str, Any]
    metrics: dict[str, dict[str, list]]

    def curve(self, metric: str) -> tuple[np.ndarray, np.ndarray] | None:
        """(steps, values) of ``metric``, sorted by step (the last value of a repeated step), or None."""
        m = self.metrics.get(metric)
        if not m or not m.get("values"):
            return None
        by_step = dict(zip(m["steps"], m["values"]))
        steps = np.array(sorted(by_step), dtype=float)
        return steps, np.array([by_step[s] for s in sorted(by_step)], dtype=float)


def read_run(path: str) -> Run:
    """A ``Run`` from ``<env>/<alg>/<id>/`` (a missing run.json reads as status ``(no run.json)``)."""
    def optional(name: str, default: Any) -> Any:
        f = os.path.join(path, name)
        return read_json(f) if os.path.isfile(f) else default
    run = optional("run.json", {"status": "(no run.json)"})
    alg_dir = os.path.dirname(os.path.abspath(path))
    return Run(path=path, env=os.path.basename(os.path.dirname(alg_dir)), alg=os.path.basename(alg_dir),
               status=str(run.get("status")), config=optional("config.json", {}),
               metrics=read_json(os.path.join(path, "metrics.json")))


def load_runs(paths: Sequence[str], include_partial: bool = False) -> list[Run]:
    """The runs under ``paths``; those not COMPLETED (or being written) are named on stderr and left out."""
    dirs = require_runs(paths)
    runs, left_out = [], 0
    for d in dirs:
        try:
            run = read_run(d)
        except RunBeingWritten as e:
            print(f"{PROG}: left out {d}: {e} is not valid JSON (a live run writing it?)", file=sys.stderr)
            left_out += 1
            continue
        if run.status != "COMPLETED" and not include_partial:
            print(f"{PROG}: left out {d}: status {run.status} (--include-partial plots it)", file=sys.stderr)
            left_out += 1
            continue
        runs.append(run)
    if not runs:
        raise PlotError(f"no runs to plot under {' '.join(paths)}: all {left_out} left out (see above; "
                        "--include-partial plots runs that are not COMPLETED)")
    return runs


def group_value(run: Run, key: str) -> str:
    """The run's value of a ``--group-by`` key, as text (``UNSET`` if its config lacks the key)."""
    if key == "config":
        return run.alg
    if key == "env":
        return run.env
    return str(config_value(run.config, key))


def group_runs(runs: Sequence[Run], keys: Sequence[str]) -> dict[tuple[str, ...], list[Run]]:
    """Runs per distinct tuple of ``keys`` values, groups in first-seen order."""
    for key in keys:
        if key not in FOLDER_KEYS and all(config_value(r.config, key) == UNSET for r in runs):
            raise PlotError(f"--group-by {key}: not a key of any run's config.json "
                            f"(nor one of {', '.join(FOLDER_KEYS)})")
    groups: dict[tuple[str, ...], list[Run]] = {}
    for r in runs:
        groups.setdefault(tuple(group_value(r, k) for k in keys), []).append(r)
    return groups


def _label_part(key: str, value: str) -> str:
    return value if key in FOLDER_KEYS else f"{key}={value}"


def group_labels(groups: Sequence[tuple[str, ...]], keys: Sequence[str]) -> list[str]:
    """Legend labels: the key values that differ between groups (``config`` / ``env`` bare, others
    key=value; a key a group's runs do not have is left out of its label, e.g. ``actor_update`` for
    FACMAC beside JAD3's individual and joint)."""
    varying = [i for i in range(len(keys)) if len({g[i] for g in groups}) > 1] or list(range(len(keys)))
    labels = []
    for g in groups:
        parts = [_label_part(keys[i], g[i]) for i in varying if g[i] != UNSET]
        labels.append(", ".join(parts) or ", ".join(_label_part(keys[i], g[i]) for i in varying))
    return labels


def default_title(runs: Sequence[Run], groups: Sequence[tuple[str, ...]], keys: Sequence[str]) -> str:
    """The runs' envs, then the ``--group-by`` values that all of several groups share (env aside)."""
    envs = ", ".join(sorted({r.env for r in runs}))
    if len(groups) < 2:
        return envs
    shared = [_label_part(k, groups[0][i]) for i, k in enumerate(keys)
              if k != "env" and len({g[i] for g in groups}) == 1]
    return " · ".join([envs, *shared])


def common_grid(curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """(grid, values): the union of the curves' steps and each curve interpolated on it, NaN outside
    the curve's own first..last step; ``values`` has one row per curve."""
    grid = np.unique(np.concatenate([steps for steps, _ in curves]))
    rows = np.full((len(curves), grid.size), np.nan)
    for i, (steps, values) in enumerate(curves):
        inside = (grid >= steps[0]) & (grid <= steps[-1])
        rows[i, inside] = np.interp(grid[inside], steps, values)
    return grid, rows


def mean_and_band(rows: np.ndarray, band: str, reps: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over the runs covering each column, and the band's lower and upper edge."""
    mean = np.nanmean(rows, axis=0)
    if band == "std":
        std = np.nanstd(rows, axis=0)
        return mean, mean - std, mean + std
    if band == "ci":
        cis = [stratified_bootstrap_ci([col[~np.isnan(col)]], np.mean, reps, 0.95, seed) for col in rows.T]
        return mean, np.array([c.low for c in cis]), np.array([c.high for c in cis])
    return mean, mean, mean


def final_score(steps_values: tuple[np.ndarray, np.ndarray], last_n: int) -> float:
    """Mean of a run's last ``last_n`` logged values."""
    return float(np.mean(steps_values[1][-last_n:]))


def aggregate_scores(groups: dict[tuple[str, ...], list[Run]], metric: str, last_n: int, reps: int,
                     seed: int) -> dict[tuple[str, ...], tuple[Interval, int]]:
    """Per group: IQM of the runs' final scores with its stratified-bootstrap 95% CI (strata = envs), and n."""
    out = {}
    for g, runs in groups.items():
        strata: dict[str, list[float]] = {}
        for r in runs:
            c = r.curve(metric)
            if c is not None:
                strata.setdefault(r.env, []).append(final_score(c, last_n))
        if not strata:
            continue
        try:
            ci = stratified_bootstrap_ci(list(strata.values()), iqm, reps, 0.95, seed)
        except ValueError as e:
            raise PlotError(f"--aggregate {metric}: group {', '.join(g)}: {e}") from None
        out[g] = ci, sum(map(len, strata.values()))
    return out


def _steps_label(x: float, _pos: Any = None) -> str:
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if abs(x) >= scale:
            return f"{x / scale:g}{suffix}"
    return f"{x:g}"


def build_figure(runs: Sequence[Run], group_by: Sequence[str], metrics: Sequence[str], band: str = "std",
                 aggregate: bool = False, last_n: int = 1, reps: int = 2000, seed: int = 0,
                 title: str | None = None, symlog: Sequence[str] = ()) -> Any:
    """The matplotlib ``Figure``: one learning-curve Axes per metric (``fig.axes[:len(metrics)]``),
    then, with ``aggregate``, one IQM Axes per metric. In a curve Axes each group draws its runs
    (``Line2D`` gid ``run:<run dir>``) and then its mean (gid ``mean:<label>``). The metrics in
    ``symlog`` get a symmetric-log y axis (linear within ±1), for values that span orders of
    magnitude and both signs (e.g. a critic's Q estimates)."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter

    if band not in BAND_TEXT:
        raise PlotError(f"--band {band}: expected one of {', '.join(BAND_TEXT)}")
    if last_n < 1:
        raise PlotError(f"--last-n {last_n}: expected a positive number of logged values")
    available = sorted({k for r in runs for k, m in r.metrics.items() if m.get("values")})
    for m in metrics:
        if m not in available:
            raise PlotError(f"--metric {m}: no run logged it; available: {', '.join(available)}")
    for m in symlog:
        if m not in metrics:
            raise PlotError(f"--symlog {m}: not among the plotted metrics ({', '.join(metrics)}); add it to --metric")
    groups = group_runs(runs, group_by)
    labels = dict(zip(groups, group_labels(list(groups), group_by)))
    colours = {g: f"C{i % 10}" for i, g in enumerate(groups)}

    n_rows = 2 if aggregate else 1
    agg_height = 0.9 + 0.35 * len(groups)
    fig = Figure(figsize=(5.5 * len(metrics), 4.2 + (agg_height if aggregate else 0.0)), layout="constrained")
    grid = fig.add_gridspec(n_rows, len(metrics), height_ratios=[4.2, agg_height][:n_rows])
    curve_axes = [fig.add_subplot(grid[0, j]) for j in range(len(metrics))]
    for ax, metric in zip(curve_axes, metrics):
        for g, group in groups.items():
            curves = [(r, r.curve(metric)) for r in group]
            missing = [r.path for r, c in curves if c is None]
            if missing:
                print(f"{PROG}: {metric}: not logged by {', '.join(missing)}", file=sys.stderr)
            curves = [(r, c) for r, c in curves if c is not None]
            if not curves:
                continue
            for r, (steps, values) in curves:
                ax.plot(steps, values, color=colours[g], lw=0.8, alpha=0.35, gid=f"run:{r.path}")
            steps, rows = common_grid([c for _, c in curves])
            shared = ~np.isnan(rows).any(axis=0)  # the mean only where every run of the group has a value
            steps, rows = steps[shared], rows[:, shared]
            mean, low, high = mean_and_band(rows, band, reps, seed)
            if band != "none":
                ax.fill_between(steps, low, high, color=colours[g], alpha=0.18, lw=0)
            ax.plot(steps, mean, color=colours[g], lw=2.2, gid=f"mean:{labels[g]}")
        ax.set_title(metric)
        if metric in symlog:
            ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(FuncFormatter(_steps_label))
        ax.grid(alpha=0.3)
    if aggregate:
        for j, metric in enumerate(metrics):
            _draw_aggregate(fig.add_subplot(grid[1, j]), aggregate_scores(groups, metric, last_n, reps, seed),
                            labels, colours, metric, last_n)
    handles = [Line2D([], [], color=colours[g], lw=2.2, label=f"{labels[g]} ({len(groups[g])} runs)") for g in groups]
    caption = ["thin: each run · bold: mean over the runs, up to the last step all of them reach", BAND_TEXT[band]]
    if aggregate:
        caption.append(f"IQM panels: 95% stratified-bootstrap CI ({reps} resamples, seed {seed})")
    longest = max((len(h.get_label()) for h in handles), default=1)
    per_row = max(1, int(5.5 * len(metrics) * 11 / longest))  # ~11 legend characters per inch of figure
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), per_row), frameon=False,
               title="\n".join(caption), title_fontsize="small")
    fig.suptitle(title if title is not None else default_title(runs, list(groups), group_by))
    return fig


def _draw_aggregate(ax: Any, scores: dict[tuple[str, ...], tuple[Interval, int]], labels: dict, colours: dict,
                    metric: str, last_n: int) -> None:
    """rliable-style intervals: one row per group, a bar over the 95% CI and a tick at the IQM."""
    order = list(scores)
    for y, g in enumerate(order):
        ci, _ = scores[g]
        ax.barh(y, ci.high - ci.low, left=ci.low, height=0.6, color=colours[g], alpha=0.75)
        ax.vlines(ci.point, y - 0.35, y + 0.35, color="black", lw=2)
    ax.set_yticks(range(len(order)), [labels[g] for g in order])
    ax.invert_yaxis()
    ax.set_xlabel(f"IQM of the final {metric}" if last_n == 1 else f"IQM of the mean of the last {last_n} {metric}")
    ax.grid(axis="x", alpha=0.3)


def output_paths(out: str) -> tuple[str, str]:
    """(png, pdf) for ``--out`` (``fig.png``, ``fig.pdf`` or ``fig``)."""
    stem, ext = os.path.splitext(out)
    if ext.lower() not in (".png", ".pdf", ""):
        raise PlotError(f"--out {out}: expected a .png name (a .pdf is written beside it)")
    return stem + ".png", stem + ".pdf"


def save_figure(fig: Any, out: str) -> tuple[str, str]:
    """Write the PNG and the PDF; returns their paths."""
    paths = output_paths(out)
    folder = os.path.dirname(os.path.abspath(paths[0]))
    if not os.path.isdir(folder):
        raise PlotError(f"--out {out}: folder {folder} does not exist")
    for p in paths:
        try:
            fig.savefig(p, dpi=150)
        except OSError as e:
            raise PlotError(f"--out {out}: cannot write {p}: {e.strerror or e}") from None
    return paths


def _split(values: Sequence[str]) -> list[str]:
    return [v for item in values for v in item.split(",") if v]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=f"python -m {PROG}", description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", help="run dirs or folders holding them (searched recursively)")
    ap.add_argument("--group-by", nargs="+", default=["env,config"], metavar="KEY",
                    help="config, env or config.json keys (dotted), comma- or space-separated (default env,config)")
    ap.add_argument("--metric", nargs="+", default=["test_return_mean"], metavar="METRIC",
                    help="logged metrics, one subplot each (default test_return_mean)")
    ap.add_argument("--out", required=True, help="PNG to write; a PDF of the same name is written beside it")
    ap.add_argument("--band", default="std", choices=list(BAND_TEXT),
                    help="around the mean: ±1 std over runs (default), a 95%% bootstrap CI of the mean, or none")
    ap.add_argument("--aggregate", action="store_true", help="add IQM panels with stratified-bootstrap 95%% CIs")
    ap.add_argument("--last-n", type=int, default=1, help="the aggregate score is the mean of each run's last N values")
    ap.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (band ci and --aggregate)")
    ap.add_argument("--seed", type=int, default=0, help="bootstrap RNG seed")
    ap.add_argument("--include-partial", action="store_true", help="also plot runs not COMPLETED")
    ap.add_argument("--title", default=None, help="figure title (default: the envs' names)")
    ap.add_argument("--symlog", nargs="+", default=[], metavar="METRIC",
                    help="metrics (of --metric) drawn on a symmetric-log y axis, linear within ±1")
    args = ap.parse_args(argv)
    try:
        if args.reps < 1:
            raise PlotError(f"--reps {args.reps}: expected a positive number of resamples")
        output_paths(args.out)
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise PlotError("matplotlib is not installed (pip install -e '.[plots]')") from None
        group_by, metrics = _split(args.group_by), _split(args.metric)
        if not group_by:
            raise PlotError("--group-by: expected at least one key")
        runs = load_runs(args.paths, args.include_partial)
        fig = build_figure(runs, group_by, metrics, args.band, args.aggregate, args.last_n, args.reps, args.seed,
                           args.title, _split(args.symlog))
        if args.aggregate:
            _print_aggregate(runs, group_by, metrics, args.last_n, args.reps, args.seed)
        png, pdf = save_figure(fig, args.out)
    except (PlotError, RunFileError) as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    print(f"{PROG}: wrote {png} and {pdf}")
    return 0


def _print_aggregate(runs: Sequence[Run], group_by: Sequence[str], metrics: Sequence[str], last_n: int,
                     reps: int, seed: int) -> None:
    from decomarl.studies.summarise import format_table
    groups = group_runs(runs, group_by)
    labels = dict(zip(groups, group_labels(list(groups), group_by)))
    rows = [[labels[g], metric, str(n), f"{ci.point:.2f}", f"{ci.low:.2f}", f"{ci.high:.2f}"]
            for metric in metrics for g, (ci, n) in aggregate_scores(groups, metric, last_n, reps, seed).items()]
    print(format_table(["group", "metric", "runs", "IQM", "CI95 low", "CI95 high"], rows))


if __name__ == "__main__":
    sys.exit(main())
