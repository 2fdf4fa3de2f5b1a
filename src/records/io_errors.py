"""One-line messages for the file-system errors a run can meet on a shared cluster.

A full disk (ENOSPC, EDQUOT), a file system remounted read-only (EROFS), a run dir made
immutable or unwritable (EPERM, EACCES), removed (ENOENT) or with a file where a folder was
(ENOTDIR, EEXIST), a name too long (ENAMETOOLONG) or a failing device (EIO): each becomes
``RunIOError`` naming the path and the cause. Other ``OSError`` (a broken pipe to an env worker)
is not a disk error and is left as it is.
"""
from __future__ import annotations

import errno
import os

from ..errors import RunIOError
from ..training.checkpoint import checkpoint_steps

DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EPERM, errno.EACCES, errno.ENOENT,
                         errno.ENOTDIR, errno.EEXIST, errno.EISDIR, errno.ENAMETOOLONG, errno.EIO})


def is_disk_error(e: BaseException) -> bool:
    return isinstance(e, OSError) and e.errno in DISK_ERRNOS


def cause(e: OSError) -> str:
    """``No space left on device (ENOSPC)``."""
    name = errno.errorcode.get(e.errno or 0, "")
    return f"{e.strerror or e}" + (f" ({name})" if name else "")


def describe(e: OSError) -> str:
    """``<path>: <cause>``, the path being the file the system call refused."""
    return f"{e.filename or '?'}: {cause(e)}"


def newest_checkpoint(run_dir: str | None) -> str | None:
    """The newest complete checkpoint file of a run, if the run dir can still be read."""
    if not run_dir:
        return None
    models = os.path.join(run_dir, "models")
    try:
        steps = checkpoint_steps(models)
    except OSError:
        return None
    return os.path.join(models, str(steps[-1]), "checkpoint.pt") if steps else None


def run_io_error(e: OSError, run_dir: str | None) -> RunIOError:
    """The ``RunIOError`` that ends a run after the disk refused a write."""
    last = newest_checkpoint(run_dir)
    if last:
        kept = f"last checkpoint {last} kept"
    elif run_dir and not os.path.isdir(run_dir):
        kept = f"the run dir {run_dir} is gone"
    else:
        kept = "no complete checkpoint in the run dir"
    return RunIOError(f"cannot write {describe(e)}; run stopped, {kept}")
