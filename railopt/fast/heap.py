"""Keep freed memory in the process heap, so the evaluator's arrays are not faulted in again on every call.

Every evaluation allocates its closed-loop matrices and kernel work arrays
afresh (about 1.5 MB per connect at 100 designs, tens of MB at 2048).  glibc
serves blocks above ``M_MMAP_THRESHOLD`` by ``mmap`` and returns them to the
system on ``free``, and trims the heap above ``M_TRIM_THRESHOLD``; the next
call then takes a page fault on each 4 KiB page it first touches.  At 100
designs that was about a millisecond of a 4-6 ms closed-loop build; measured
side by side in one process (alternating settings, median of paired runs) a
whole evaluation took 0.83-0.91 of the time with the heap kept.

:func:`keep_freed_memory` raises both glibc thresholds (``mallopt``) once per
process: blocks up to :data:`MMAP_THRESHOLD` come from the heap, and up to
:data:`TRIM_THRESHOLD` of freed memory stays there for the next call (the
resident size no longer shrinks after a large population).  Elsewhere than
glibc it does nothing; ``RAILOPT_KEEP_FREED_MEMORY=0`` turns it off.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["keep_freed_memory", "MMAP_THRESHOLD", "TRIM_THRESHOLD"]

#: blocks below this come from the heap (glibc ``M_MMAP_THRESHOLD``)
MMAP_THRESHOLD = 64 << 20
#: freed memory kept at the top of the heap (glibc ``M_TRIM_THRESHOLD``)
TRIM_THRESHOLD = 256 << 20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_DONE: bool | None = None


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds once per process; True where they were set."""
    global _DONE
    if _DONE is not None:
        return _DONE
    _DONE = False
    if os.environ.get("RAILOPT_KEEP_FREED_MEMORY", "1").strip().lower() in ("0", "false", "no", "off"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    _DONE = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    return _DONE
