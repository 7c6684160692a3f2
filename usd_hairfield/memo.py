"""Values built once per live object: the per-mesh (or per-plan) tables the stages ask for again
and again, held weakly so that they go with the object they were built for."""

from __future__ import annotations

import threading
import weakref


class PerObject:
    """Values built once per owner object (held weakly) and key.

    ``get(owner, build, key)`` returns the value built for ``owner`` and ``key``, calling ``build()``
    the first time. The builds run under one lock: a coat's chunks growing in threads wait for the
    first one's build instead of each making its own.
    """

    def __init__(self):
        self._values: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._lock = threading.RLock()

    def get(self, owner, build, key=None):
        with self._lock:
            values = self._values.setdefault(owner, {})
            if key not in values:
                values[key] = build()
            return values[key]
