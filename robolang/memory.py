"""Keeping freed large blocks for reuse, so that batched calls do not fault pages afresh.

The engine's batched calls (``fkine``, ``rne``, the planners, ``with_dynamics``) work on
``(N, n)`` and ``(3, N)`` temporaries of a few hundred kilobytes to tens of megabytes.
glibc's allocator hands blocks above its mmap threshold (128 KiB at first, moving up to
the largest block freed) to fresh ``mmap`` mappings and returns the top of its heap to the
system beyond the trim threshold: every call then touches new pages, and each first touch
is a minor page fault (about 1,350 per 10,000-sample ``with_dynamics``; about 2.5 µs each
on the project's machine). :func:`retain_freed_memory` fixes the mmap threshold at
:data:`MMAP_THRESHOLD` and the trim threshold at :data:`TRIM_THRESHOLD`, so that blocks
below the first come from the heap and up to the second of freed heap stays mapped for
the next call (docs/performance.md, page faults). It changes nothing but where the C
allocator takes memory from; where glibc is not the C library it does nothing.

It is a setting of the whole process, so the library never makes it on import: robolang's
own processes (the ``robolang`` command, the compute server) call it at start, and a
program that uses the Python API may call it too.
"""

from __future__ import annotations

import ctypes
import sys

#: Blocks below this come from the heap (and are reused) instead of fresh mappings, bytes.
MMAP_THRESHOLD = 64 * 1024 * 1024
#: Freed heap kept mapped for reuse, at most, bytes.
TRIM_THRESHOLD = 256 * 1024 * 1024
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def retain_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds (see the module notes); True if it did.

    Idempotent; the same for every caller (a property of the process's allocator).
    """
    if not sys.platform.startswith("linux"):
        return False
    mallopt = None
    # the interpreter's own symbols first (its C library): ctypes.util.find_library would
    # run ``ldconfig -p`` in a subprocess, ≈ 7 ms of every start (docs/performance.md)
    for name in (None, "libc.so.6"):
        try:
            mallopt = ctypes.CDLL(name).mallopt
            break
        except (OSError, AttributeError):
            continue
    if mallopt is None:
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
