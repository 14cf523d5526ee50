"""Keep freed memory in the process heap, so the evaluator's arrays are not faulted in again on every call.

Every evaluation allocates its closed-loop matrices and kernel work arrays
afresh (about 1.5 MB per connect at 100 designs, tens of MB at 2048).  glibc
serves blocks above ``M_MMAP_THRESHOLD`` by ``mmap`` and returns them to the
system on ``free``, and trims the heap above ``M_TRIM_THRESHOLD``; the next
call then takes a page fault on each 4 KiB page it first touches (inside a
closed-loop build at 100 designs the compiled tape took 1.5 ms against
0.18 ms on warm buffers).  Measured in separate processes, alternating,
against glibc's own defaults: ``build`` at 1000 designs 30-44 ms -> 15-19 ms;
at 100 designs no difference above the host's noise.

:func:`keep_freed_memory` raises both glibc thresholds (``mallopt``) once per
process: blocks up to :data:`MMAP_THRESHOLD` come from the heap, and up to
:data:`TRIM_THRESHOLD` of freed memory stays there for the next call (the
resident size no longer shrinks after a large population).  Elsewhere than
glibc it does nothing; ``RAILOPT_KEEP_FREED_MEMORY=0`` turns it off.
"""
from __future__ import annotations

import ctypes

from .. import env_off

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
    if env_off("RAILOPT_KEEP_FREED_MEMORY"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt     # the process's own symbols: libc's where it has one
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    _DONE = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    return _DONE
