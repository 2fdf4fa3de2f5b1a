"""Console, Sacred and TensorBoard logging of scalars.

TensorBoard's event writer writes from a thread of its own; a write the disk refuses there is
raised again in the loop by the next ``log_stat`` or ``flush`` (as the other disk errors, one
line naming the event file), never printed as the thread's traceback.
"""
from __future__ import annotations

import logging
import sys
import threading
from collections import defaultdict
from typing import Any, Callable

import numpy as np

from .io_errors import is_disk_error


class CurrentStderrHandler(logging.Handler):
    """Writes to whatever ``sys.stderr`` is *now* (Sacred's ``sys`` capture swaps it), via tqdm.write."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm
            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # pragma: no cover - logging must never raise
            self.handleError(record)


def console_logger(name: str = "decomarl") -> logging.Logger:
    log = logging.getLogger(name)
    if not any(isinstance(h, CurrentStderrHandler) for h in log.handlers):
        h = CurrentStderrHandler()
        h.setFormatter(logging.Formatter(CONSOLE_FORMAT, "%H:%M:%S"))
        log.addHandler(h)
    log.setLevel(logging.INFO)
    log.propagate = False
    return log


CONSOLE_FORMAT = "[%(levelname)s %(asctime)s] %(message)s"


class Logger:
    """``log_stat`` sends a scalar to Sacred (``log_scalar``), TensorBoard and the console summary."""

    CONSOLE_KEYS = ("episode", "return_mean", "epsilon", "sigma", "test_return_mean", "test_ep_length_mean",
                    "loss", "critic_loss", "actor_loss", "env_steps_per_s", "updates_per_s", "update_to_data")

    def __init__(self, console: logging.Logger, sacred_run: Any = None, tb_dir: str | None = None,
                 flush: Callable[[], None] | None = None) -> None:
        self.console = console
        self.sacred_run = sacred_run
        self._flush = flush
        self.writer = None
        self.io_error: OSError | None = None  # a refused TensorBoard write met at close()
        if tb_dir:
            from torch.utils.tensorboard import SummaryWriter
            _quiet_event_writer_threads()
            self.writer = SummaryWriter(tb_dir)
            self.tb_file = getattr(self.writer.file_writer.event_writer, "_file_name", tb_dir)
        self.recent: dict[str, list[tuple[int, float]]] = defaultdict(list)

    def log_stat(self, key: str, value: float, t: int) -> None:
        value = float(value)
        self.recent[key].append((t, value))
        if self.sacred_run is not None:
            self.sacred_run.log_scalar(key, value, t)
        if self.writer is not None:
            self._tb(self.writer.add_scalar, key, value, t)

    def print_recent(self, t_env: int) -> None:
        """One console line with the latest value of each headline stat."""
        parts = [f"t_env {t_env}"]
        for k in self.CONSOLE_KEYS:
            if self.recent.get(k):
                v = self.recent[k][-1][1]
                parts.append(f"{k} {v:.0f}" if k == "episode" else f"{k} {v:.4g}")
        self.console.info(" | ".join(parts))

    def flush(self) -> None:
        """Write the metrics logged so far to disk (Sacred's metrics.json, the TensorBoard file), so
        that a killed run loses at most what it logged since the last flush."""
        if self._flush is not None:
            self._flush()
        if self.writer is not None:
            self._tb(self.writer.flush)

    def close(self) -> None:
        """Close the event file; a write its thread could not make is kept in ``io_error``."""
        if self.writer is not None:
            try:
                self._tb(self.writer.flush)
            except OSError as e:
                self.io_error = e
            finally:
                self.writer.close()

    def _tb(self, call: Callable[..., None], *args: Any) -> None:
        """A call of the TensorBoard writer; its thread's refused write names the event file."""
        try:
            call(*args)
        except OSError as e:
            if e.filename is None:
                e.filename = self.tb_file
            raise


def _quiet_event_writer_threads() -> None:
    """Keep the traceback of a disk error in TensorBoard's writer thread off stderr: the writer
    raises it again in the loop (``Logger._tb``)."""
    previous = threading.excepthook
    if getattr(previous, "quiets_event_writers", False):
        return

    def hook(args: Any) -> None:
        if type(args.thread).__name__ == "_AsyncWriterThread" and is_disk_error(args.exc_value):
            return
        previous(args)

    hook.quiets_event_writers = True  # type: ignore[attr-defined]
    threading.excepthook = hook


def mean_stats(stats: list[dict[str, float]]) -> dict[str, float]:
    """Average a list of per-update stat dicts key by key, each key over the dicts that have it
    (JAD3's actor stats come from its actor steps only); keys in first-seen order."""
    keys = dict.fromkeys(k for s in stats for k in s)
    return {k: float(np.mean([s[k] for s in stats if k in s])) for k in keys}
