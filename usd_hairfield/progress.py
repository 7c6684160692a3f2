"""A progress display on stderr: only on a terminal, silent with ``--quiet`` or when piped."""

from __future__ import annotations

import sys
import time


class Progress:
    """``with Progress(total, "growing") as bar: bar.advance(n)`` — redraws at most 10 times a second."""

    def __init__(self, total: int, label: str, *, enabled: bool = True, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total, self.label, self.done = max(int(total), 1), label, 0
        self._last = 0.0

    def __enter__(self) -> "Progress":
        return self

    def advance(self, amount: int = 1) -> None:
        self.done += amount
        now = time.monotonic()
        if self.enabled and (now - self._last > 0.1 or self.done >= self.total):
            self._last = now
            share = min(self.done / self.total, 1.0)
            bar = "#" * int(30 * share)
            self.stream.write(f"\r{self.label} [{bar:<30}] {100 * share:5.1f}%")
            self.stream.flush()

    def __exit__(self, *exc) -> None:
        if self.enabled:
            self.stream.write("\r" + " " * (len(self.label) + 40) + "\r")
            self.stream.flush()
