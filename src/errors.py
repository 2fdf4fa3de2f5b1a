"""Errors that end a run with one line: what went wrong, where, and what to do.

``ConfigError`` is bad input (a key, value or file), raised before a run directory exists;
``main.py`` prints it and ``RunError`` messages as one line (the traceback stays in the run's
``run.json``) and exits 1; ``RunInterrupted`` ends a run with status INTERRUPTED.
"""
from __future__ import annotations

import warnings

# Sacred imports pkg_resources, whose deprecation warning would break the one-line error contract of
# every command that reads a config (they all import ConfigError from here first)
warnings.filterwarnings("ignore", message="pkg_resources is deprecated", category=UserWarning)

from sacred.utils import SacredInterrupt  # noqa: E402 - after the filter


class ConfigError(ValueError):
    """Bad config input; its message is one line naming the key or file."""


class RunError(RuntimeError):
    """A failure inside a run whose message is one line that names the cause."""


class NonFiniteError(RunError):
    """A loss, gradient norm, Q value or action became NaN or infinite."""


class RunIOError(RunError):
    """The disk refused a write of the run (full, read-only, removed, not permitted, ...)."""


class CheckpointError(RunError, ValueError):
    """A checkpoint that cannot be loaded or does not fit this run's networks."""


class RunInterrupted(SacredInterrupt):
    """SIGTERM or SIGINT: the run saved a checkpoint and stops (Sacred status INTERRUPTED)."""

    STATUS = "INTERRUPTED"

    def __init__(self, message: str, signum: int) -> None:
        super().__init__(message)
        self.signum = signum
