"""Keep freed memory mapped (glibc ``mallopt``), so that an update's temporaries reuse pages.

A QMIX update on 15-piston Pistonball allocates and frees tens of MB of temporaries; with glibc's
defaults large blocks are mmap'ed and returned to the kernel on free, and every update then
faults its pages in again (~42,600 minor page faults and ~70 ms of system time per update).
Raising the mmap and trim thresholds keeps those pages: ~570 faults and ~1 ms, and the update
runs ~1.2x faster (``bench/allocator.py``; numbers in docs/performance.md). Applied by the run to its own process (``keep_freed_memory``); a no-op
where the C library is not glibc.
"""
from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3  # glibc's mallopt parameters
THRESHOLD = 1 << 30  # blocks below 1 GiB come from the heap, and up to 1 GiB of freed heap is kept
TOP_PAD = 64 << 20


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds for this process; True if glibc took them."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
        mallopt = libc.mallopt if libc is not None else None
    except (OSError, AttributeError):
        return False
    if mallopt is None:
        return False
    return all(mallopt(p, v) == 1 for p, v in ((M_MMAP_THRESHOLD, THRESHOLD), (M_TRIM_THRESHOLD, THRESHOLD),
                                                 (M_TOP_PAD, TOP_PAD)))
