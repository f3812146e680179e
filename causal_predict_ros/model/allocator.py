"""Keep freed memory in the process (glibc malloc), so that each prediction does not page-fault again.

A removal pass allocates and frees tensors of 0.1 to 10 MB in every layer. glibc serves blocks of that
size with fresh mmap'd pages, or trims them off its heap when they are freed, so every call touches
new pages and the kernel zero-fills each on its first write. On a virtual machine that fault costs
several microseconds, and the removal pass, whose tensors are the largest, pays it most:
``bench/bench_predict.py --allocator`` measures both settings in turns.

Fixing the two thresholds makes glibc keep what was freed for the next call: resident size stays at
the largest working set seen so far instead of breathing with every call. Elsewhere than glibc this
does nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3   # mallopt parameters, from glibc's <malloc.h>
MMAP_THRESHOLD = 32 << 20     # blocks below it come from the heap: glibc's largest allowed value on 64-bit
TRIM_THRESHOLD = 256 << 20    # free memory the heap keeps at its top before returning any to the OS


def retain_freed_memory() -> bool:
    """Make glibc keep freed blocks below MMAP_THRESHOLD for reuse; True if it took both settings."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):            # not glibc
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))


def no_primitive_cache() -> None:
    """Turn off oneDNN's primitive cache in this process, before torch first runs an operation.

    oneDNN keeps a primitive for every new tensor shape it meets (up to 1,024), and the removal pass's
    shapes change with every crowd: a process running it grew by about a gigabyte in a minute and gained
    no speed from the cache (bench/bench_primitive_cache.py). A forecast-only process keeps it: its
    shapes are few (one per crowd size), and the cache saves it a little time."""
    os.environ.setdefault("ONEDNN_PRIMITIVE_CACHE_CAPACITY", "0")
