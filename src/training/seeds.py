"""``seeds=[s1, s2, ...]`` (or ``resume=[<dir>, <dir>, ...]``): each seed an ordinary run.

Every seed's run is ``src/main.py`` in a process of its own with ``seed=<s>`` in place of
``seeds=[...]`` (or ``resume=<dir>`` in place of the list), so its run dir, record and curves are
those of the run ``seed=<s>`` alone, bit for bit. ``seeds_parallel`` runs go at once; the runs
start in the order of the list (so Sacred's run ids follow it) and their console lines start with
``[seed <s>]``. Several seeds as one batched computation in one process measured slower than
separate runs on a CPU (docs/performance.md), so they are not trained that way.

SIGTERM / SIGINT are passed on to the running runs (each saves a checkpoint and ends
INTERRUPTED); the runs not yet started are not started. Exit code: 0 when every run completed,
else the first other code in the list's order.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from typing import Any, Sequence

from ..records.run_dir_file import RUN_DIR_FILE, read_run_dirs, record_run_dir

MAIN = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "main.py")
NOT_STARTED = 128 + signal.SIGTERM  # the exit code of a run a signal kept from starting


@dataclass
class SeedRun:
    """One run of the list: its label, the ``with`` updates that make it, its process."""

    label: str
    updates: list[str]
    proc: subprocess.Popen | None = None
    run_dir_file: str = ""


def seed_runs(argv: Sequence[str], cfg: dict[str, Any]) -> list[SeedRun]:
    """The runs of ``seeds`` (or of a ``resume`` list): ``argv``'s ``with`` updates less
    ``seeds=`` and ``resume=``, plus this run's own ``seed=`` / ``resume=``."""
    updates = list(argv[argv.index("with") + 1:]) if "with" in argv else []
    kept = [u for u in updates if not u.startswith(("seeds=", "resume=", "seeds_parallel="))]
    if isinstance(cfg.get("resume"), list):
        return [SeedRun(f"[{os.path.basename(os.path.normpath(d))}]", [*kept, f"resume={d}"]) for d in cfg["resume"]]
    return [SeedRun(f"[seed {s}]", [*kept, f"seed={int(s)}", "use_tqdm=False"]) for s in cfg["seeds"]]


class SeedRunner:
    """Runs ``runs`` as ``python src/main.py <flags> with <updates>``, ``parallel`` at a time."""

    def __init__(self, flags: Sequence[str], runs: list[SeedRun], parallel: int) -> None:
        self.flags, self.runs, self.parallel = list(flags), runs, max(1, int(parallel))
        self.stop_signal: int | None = None
        self.pumps: list[threading.Thread] = []
        self.tmp = tempfile.mkdtemp(prefix="decomarl_seeds_")

    def _on_signal(self, signum: int, frame: Any) -> None:  # noqa: ARG002 - signal handler signature
        self.stop_signal = signum
        for run in self.runs:
            if run.proc is not None and run.proc.poll() is None:
                run.proc.send_signal(signum)

    def run(self) -> int:
        handlers = {s: signal.signal(s, self._on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            for run in self.runs:
                while self.stop_signal is None and sum(self.running(r) for r in self.runs) >= self.parallel:
                    time.sleep(0.2)
                if self.stop_signal is not None:
                    break
                self.start(run)
            for run in self.runs:
                if run.proc is not None:
                    run.proc.wait()
        finally:
            for s, h in handlers.items():
                signal.signal(s, h)
            for t in self.pumps:
                t.join()
            shutil.rmtree(self.tmp, ignore_errors=True)
        return self.exit_code()

    @staticmethod
    def running(run: SeedRun) -> bool:
        return run.proc is not None and run.proc.poll() is None

    def start(self, run: SeedRun) -> None:
        """Start ``run`` and wait until it has its run dir (or has ended), so the next run's
        Sacred id comes after its own; record that dir for whatever started this process."""
        run.run_dir_file = os.path.join(self.tmp, f"run_dir_{self.runs.index(run)}")
        env = {**os.environ, RUN_DIR_FILE: run.run_dir_file}
        run.proc = subprocess.Popen([sys.executable, MAIN, *self.flags, "with", *run.updates], env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1,
                                    start_new_session=True)  # a terminal's Ctrl-C reaches it once, from here
        for stream, out in ((run.proc.stdout, sys.stdout), (run.proc.stderr, sys.stderr)):
            t = threading.Thread(target=pump, args=(stream, out, run.label), daemon=True)
            t.start()
            self.pumps.append(t)
        while not read_run_dirs(run.run_dir_file) and run.proc.poll() is None and self.stop_signal is None:
            time.sleep(0.1)
        outer = os.environ.get(RUN_DIR_FILE)
        for run_dir in read_run_dirs(run.run_dir_file) if outer else ():
            record_run_dir(outer, run_dir)

    def exit_code(self) -> int:
        codes = [NOT_STARTED if r.proc is None else exit_status(r.proc.returncode) for r in self.runs]
        not_started = [r.label for r in self.runs if r.proc is None]
        if not_started:
            print(f"decomarl: interrupted: not started: {' '.join(not_started)}", file=sys.stderr)
        return next((c for c in codes if c != 0), 0)


def exit_status(returncode: int) -> int:
    """A process's exit code as a shell shows it: 128 + N for one killed by signal N."""
    return 128 - returncode if returncode < 0 else returncode


def pump(stream: Any, out: Any, label: str) -> None:
    """Copy a run's output lines to ``out``, each after the run's label."""
    for line in stream:
        out.write(f"{label} {line}")
        out.flush()
    stream.close()
