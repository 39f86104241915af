"""This process's memory: how much it holds (RSS), and handing freed heap pages back to the system.

Runs that share a process (``train.py train --workers 1``, a pool worker's next seed) free what
a run allocated, but glibc's allocator keeps freed pages in its heaps: the Panda's second run in a
process showed +109 MB of RSS that a ``malloc_trim(0)`` gave back (docs/benchmarks.md, "Memory
over runs in one process"). A run therefore trims the heaps when it ends.
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["release_free_memory", "resident_megabytes"]


def resident_megabytes() -> float:
    """This process's resident set size in MB (Linux ``/proc``; elsewhere the peak from ``resource``)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def release_free_memory() -> bool:
    """Hand the free pages of the C heaps back to the system (glibc's ``malloc_trim(0)``).

    :returns: False where there is no glibc (macOS, Windows, musl): nothing is done there.
    """
    try:
        trim = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return False
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    trim(0)
    return True
