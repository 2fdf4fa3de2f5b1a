"""The file a run names its run dir in, for whatever started it (a sweep job): one absolute run
dir per line, so a ``seeds=[...]`` process lists each of its runs and a resumed run adds nothing."""
from __future__ import annotations

import os
import threading

RUN_DIR_FILE = "DECOMARL_RUN_DIR_FILE"  # env var: the path of that file

_lock = threading.Lock()  # the seed runs of one process record from their own threads


def record_run_dir(path: str, run_dir: str) -> None:
    """Add ``run_dir`` to the file at ``path`` (once; the lines already there are kept)."""
    run_dir = os.path.abspath(run_dir)
    with _lock:
        dirs = read_run_dirs(path)
        if run_dir not in dirs:
            _write(path, [*dirs, run_dir])


def write_run_dirs(path: str, run_dirs: list[str]) -> None:
    """The file at ``path`` lists exactly ``run_dirs``."""
    with _lock:
        _write(path, [os.path.abspath(d) for d in run_dirs])


def _write(path: str, run_dirs: list[str]) -> None:
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        f.write("".join(f"{d}\n" for d in run_dirs))
    os.replace(tmp, path)  # whoever reads it sees the old list or the new one, never half of one


def read_run_dirs(path: str) -> list[str]:
    """The run dirs recorded at ``path`` (none before a run got that far)."""
    try:
        with open(path) as f:
            return [line.strip() for line in f if line.strip()]
    except OSError:
        return []
