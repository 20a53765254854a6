"""Giving freed memory back to the operating system.

A house's bundle (meshes, maps, distance fields) and its GL upload are hundreds of
allocations of kilobytes to megabytes. glibc's allocator keeps the memory of freed ones in
its heaps, fragmented, so that a process that keeps switching houses grows: the soak test
(``experiments.soak``, 8 houses through a 4-house cache) measured resident memory 14 % up
after 10 rounds with the number of Python objects constant. ``malloc_trim(0)`` returns the
free pages; it costs milliseconds, so it is called once per newly built house (which costs
about a second), not per step.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import sys


@functools.cache
def _libc_malloc_trim():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        return libc.malloc_trim  # glibc only; musl has no malloc_trim
    except (OSError, AttributeError):
        return None


def release_freed_memory() -> bool:
    """Return the allocator's free memory to the OS (glibc ``malloc_trim(0)``); False where
    the C library has no such call (macOS, Windows, musl)."""
    trim = _libc_malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True
