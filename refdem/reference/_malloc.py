"""Keep large NumPy temporaries on the heap instead of fresh mmap pages.

The reference backend creates many short-lived arrays of a few MB per step (one entry per
contact).  glibc serves blocks above its mmap threshold with new pages that the kernel must
zero and fault in, and returns them on free; for this workload that page-fault traffic cost
about a third of the step time.  Raising the threshold (and the trim threshold) lets freed
blocks be reused.  Only the allocator's policy changes, never a number; on a C library
without ``mallopt`` this does nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3
_done = False


def tune() -> bool:
    """Apply once per process; True if the allocator accepted the settings."""
    global _done
    if _done:
        return True
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    ok = bool(mallopt(_M_MMAP_THRESHOLD, 32 * 1024 * 1024))
    ok &= bool(mallopt(_M_TRIM_THRESHOLD, 256 * 1024 * 1024))
    ok &= bool(mallopt(_M_TOP_PAD, 64 * 1024 * 1024))
    _done = ok
    return ok
