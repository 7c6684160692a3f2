"""Constraint and groom primvars read flattened and checked against their rules (``schema.rules.PRIMVARS``).

Every primvar is read flattened (``ComputeFlattened``), so indexed primvars work everywhere. The
validators read through the same class in its "collect every problem" mode.
"""

from __future__ import annotations

import numpy as np
from pxr import UsdGeom

from ..errors import ConstraintError
from ..schema import rules, tokens


class PrimvarReader:
    """Reads one mesh's primvars at one time and brings them to points, faces or face-vertices.

    Parameters
    ----------
    prim : the Mesh.
    sizes : values a primvar of each interpolation holds on the mesh (``topology.primvar_sizes``).
    time : the ``Usd.TimeCode`` to read at.
    problems : None: raise the first problem (a ConstraintError); a list: append every problem to
        it and read on, a primvar with a problem reading as not authored.
    """

    def __init__(self, prim, sizes: dict[str, int], time, problems: list | None = None):
        self.primvars, self.sizes, self.time, self.problems = UsdGeom.PrimvarsAPI(prim), sizes, time, problems

    def _report(self, message: str) -> None:
        rules.report(ConstraintError(message), self.problems)

    def raw(self, name: str):
        """(values float64, interpolation) of any authored primvar, unchecked but finite, or (None, None)."""
        primvar = self.primvars.GetPrimvar(tokens.primvar_base(name))
        if not primvar or not primvar.HasAuthoredValue():
            return None, None
        values = primvar.ComputeFlattened(self.time)
        if values is None:
            return None, None
        values = np.asarray(values, dtype=np.float64)
        if not np.isfinite(values).all():
            self._report(f"{name} has non-finite values")
            return None, None
        return values, str(primvar.GetInterpolation())

    def read(self, name: str):
        """(values (k,) float64, interpolation) of a primvar of ``rules.PRIMVARS`` that keeps its rule
        (allowed interpolation, as many values as it needs, finite, not negative where it must not
        be), or (None, None) when it is not authored (or, collecting, breaks the rule)."""
        rule = rules.PRIMVARS[name]
        primvar = self.primvars.GetPrimvar(tokens.primvar_base(name))
        if not primvar or not primvar.HasAuthoredValue():
            return None, None
        interpolation = str(primvar.GetInterpolation())
        found = [rule.interpolation_problem(interpolation)]
        flat = primvar.ComputeFlattened(self.time)
        if flat is None:
            found.append(rule.flatten_problem())
        else:
            values = np.asarray(flat, dtype=np.float64).ravel()
            found.append(rule.size_problem(len(values), interpolation, self.sizes.get(interpolation)))
            found += rule.value_problems(values)
        found = [message for message in found if message]
        for message in found:
            self._report(message)
        return (None, None) if found else (values, interpolation)

    def to_domain(self, name: str, default: float = 0.0) -> np.ndarray:
        """(k,) float64 values of the primvar on its domain (its rule's first interpolation: points,
        faces or face-vertices), ``default`` where it is not authored."""
        values, interpolation = self.read(name)
        size = self.sizes[rules.PRIMVARS[name].interpolations[0]]
        if values is None:
            return np.full(size, float(default))
        if interpolation == "constant":
            return np.full(size, float(values[0]))
        return values
