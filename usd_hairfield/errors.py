"""The package's exceptions: one base class, small named subclasses.

Every error carries the file, the prim and the problem, and renders as one line
``file: prim: problem`` so that the command line can print it as is (exit code 2).
"""

from __future__ import annotations


class HairFieldError(Exception):
    """Base of every error this package raises on purpose."""

    def __init__(self, problem: str, *, file: str | None = None, prim: str | None = None):
        super().__init__(problem)
        self.problem = problem
        self.file = file
        self.prim = prim

    def located(self, *, file: str | None = None, prim: str | None = None) -> "HairFieldError":
        """Fill in the file and prim where the raiser did not know them; returns self."""
        if self.file is None:
            self.file = file
        if self.prim is None:
            self.prim = prim
        return self

    def __str__(self) -> str:
        parts = [p for p in (self.file, self.prim) if p]
        return ": ".join(parts + [self.problem])


class InputError(HairFieldError):
    """The input cannot be read or is invalid (missing file, not USD, bad attribute values)."""


class TopologyError(InputError):
    """The mesh topology cannot be used (non-manifold edge, indices out of range, empty mesh)."""


class ConstraintError(InputError):
    """A constraint or groom primvar has the wrong size, interpolation or value."""


class BudgetError(HairFieldError):
    """The requested coat would exceed the memory budget."""


class OutputError(HairFieldError):
    """An output file could not be written."""


class MapError(HairFieldError):
    """A direction map could not be baked or written (OpenImageIO reported an error)."""


class SchedulerError(HairFieldError):
    """The Dask scheduler cannot be reached, or the distributed extra is not installed."""
