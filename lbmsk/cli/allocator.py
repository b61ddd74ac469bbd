"""Keep freed memory for reuse: glibc's allocator tuned for numpy's large temporaries.

A numpy expression on per-frame arrays of a long trial makes temporaries of 0.1-10 MB. glibc's
``malloc`` hands such blocks out by ``mmap`` (above its threshold) or at the top of the heap, and
returns them to the system when they are freed (``munmap``, or a heap trim once the free top
exceeds 128 kB), so the next temporary of the same size faults in fresh zeroed pages: about 4,000
page faults per call of the external-force Jacobian product on 10,000 frames, a third of its time
in the kernel. :func:`tune_allocator` makes blocks below 32 MB come from the heap and keeps up
to 128 MB of freed heap top for reuse. Measured (benchmarks/README.md, last section): page faults
of a 10,000-frame inverse dynamics run, file in to file out, from ~7,000 to ~600, and the run 5-10 %
faster (the J^T w of the external forces alone 2.4x, 38.7 -> 16.3 ms, on a loaded machine). The cost is
memory: a process may keep up to 128 MB it no longer uses (freed blocks of 32 MB and more still go back at once).

The ``lbmsk`` command calls it at start (it is the process's owner). A library should not change
its host's allocator on import, so ``import lbmsk`` does not: a program that calls lbmsk in its
own process may call :func:`tune_allocator` itself. Anywhere but glibc (macOS, Windows, musl) it
does nothing and returns False.
"""

from __future__ import annotations

import functools
import os

# mallopt parameters of glibc's <malloc.h>
_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3

MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's largest (HEAP_MAX_SIZE / 2 on 64-bit systems)
TRIM_THRESHOLD_BYTES = 128 * 1024 * 1024
TOP_PAD_BYTES = 16 * 1024 * 1024  # the heap grows by at least this much at a time


@functools.lru_cache(maxsize=1)
def tune_allocator() -> bool:
    """Set glibc's mmap threshold, trim threshold and top pad as the module docstring says; True
    if they were set (glibc), False where there is no ``mallopt`` to set them. Idempotent."""
    try:
        if not os.confstr("CS_GNU_LIBC_VERSION"):
            return False
    except (AttributeError, ValueError, OSError):  # not glibc (or no confstr: Windows)
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt  # the interpreter's own C library
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    settings = ((_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES), (_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES),
                (_M_TOP_PAD, TOP_PAD_BYTES))
    return all(mallopt(parameter, value) == 1 for parameter, value in settings)  # mallopt returns 1 on success
