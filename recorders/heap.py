"""Freed C-heap memory back to the OS (glibc's malloc_trim; elsewhere a no-op).

The sinks allocate and free large buffers all the time (MCAP chunks of ~8 MB, rows of images, Arrow
columns). glibc keeps freed blocks in its arenas rather than returning them, so a long run's resident
memory crept up ~3 KB a frame (tools/bench_recorders.py --long) although nothing was kept; trimming at
every flush (~0.1 ms) keeps it flat.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable


def _malloc_trim() -> Callable[[int], int] | None:
    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError, TypeError):  # not glibc (macOS, musl, Windows)
        return None
    trim.argtypes = [ctypes.c_size_t]
    trim.restype = ctypes.c_int
    return trim


_TRIM = _malloc_trim()


def release_freed_memory() -> bool:
    """Return the heap's free pages to the OS; False where the C library cannot."""
    if _TRIM is None:
        return False
    _TRIM(0)
    return True
