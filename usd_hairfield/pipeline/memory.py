"""Freed memory handed back to the system between the stages of a long run.

numpy's large temporaries come from the C heap; glibc keeps what they free for later and raises its
threshold for giving big blocks back, so a run that plans ten million roots and then grows chunk
after chunk reports a resident size well above what it holds (at 3M hairs: 404 MiB resident for
250 MiB held after planning). ``malloc_trim`` returns the free pages; elsewhere than glibc this is a
no-op.
"""

from __future__ import annotations

import ctypes
import functools


@functools.cache
def _trim():
    # The process's own symbols include the C library's: no search for it (``ctypes.util`` runs
    # ``ldconfig`` in a child process, and loads ``subprocess`` to do so).
    try:
        return ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError, TypeError):
        return None


def release_free_memory() -> None:
    """Give the heap's free pages back to the system (glibc's ``malloc_trim``)."""
    trim = _trim()
    if trim is not None:
        trim(0)
