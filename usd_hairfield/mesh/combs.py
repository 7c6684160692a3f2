"""``rel hairfield:combs`` → the comb strokes of a mesh, as polylines in its local space (SPEC §11).

A target is a ``BasisCurves`` prim (each of its curves is one stroke) or a prim whose descendant
``BasisCurves`` all count; any other target is an error. Strokes may live anywhere in the stage: their
points go through their own world transform and the inverse of the mesh's, at the mesh's rest time.
The control points are the stroke's polyline (a cubic's hull: close enough to say which way to comb).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import ConstraintError
from ..schema import rules, tokens


@dataclass(frozen=True, eq=False)
class CombStroke:
    """One stroke: ``name`` as warnings say it (the curves prim, with ``[i]`` when it holds several),
    ``points`` (k, 3) float64 in the mesh's local space, first point to last."""

    name: str
    points: np.ndarray


def read_combs(prim: Usd.Prim, time=Usd.TimeCode.Default(), *, problems: list | None = None
               ) -> tuple[CombStroke, ...]:
    """The comb strokes of a mesh (none when ``hairfield:combs`` is not authored).

    Raises
    ------
    ConstraintError
        A target that does not exist, is not a curve and holds none, or a stroke with fewer than two
        points or non-finite ones (unless collecting into ``problems``: such targets are left out).
    """
    relationship = prim.GetRelationship(tokens.COMBS)
    targets = relationship.GetForwardedTargets() if relationship else []
    if not targets:
        return ()
    stage, where = prim.GetStage(), str(prim.GetPath())
    to_mesh = np.linalg.inv(_world(prim, time))
    strokes = []
    for target in targets:
        curves = _curves(stage.GetPrimAtPath(target), target, where, problems)
        for curve in curves:
            strokes += _strokes(curve, _world(curve, time) @ to_mesh, time, where, problems)
    return tuple(strokes)


def _world(prim: Usd.Prim, time) -> np.ndarray:
    """(4, 4) local-to-world matrix for row vectors (USD's convention)."""
    return np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time), dtype=np.float64)


def _curves(target: Usd.Prim, path, where: str, problems) -> list[Usd.Prim]:
    """The BasisCurves a target stands for; a problem when it stands for none."""
    if target and target.IsA(UsdGeom.BasisCurves):
        return [target]
    found = [p for p in Usd.PrimRange(target) if p.IsA(UsdGeom.BasisCurves)] if target else []
    if not found:
        what = (f"a {target.GetTypeName() or 'typeless'} prim with no BasisCurves below it" if target
                else "which does not exist")
        rules.report(ConstraintError(f"{tokens.COMBS} targets {path}, {what}; a comb is a BasisCurves "
                                     f"stroke or a prim holding them", prim=where), problems)
    return found


def _strokes(curve: Usd.Prim, to_mesh: np.ndarray, time, where: str, problems) -> list[CombStroke]:
    """The strokes of one BasisCurves prim in mesh-local space."""
    basis = UsdGeom.BasisCurves(curve)
    points = np.asarray(basis.GetPointsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(basis.GetCurveVertexCountsAttr().Get(time) or [], dtype=np.int64)
    name = str(curve.GetPath())
    if not len(counts) or counts.sum() != len(points) or (counts < 2).any() or not np.isfinite(points).all():
        rules.report(ConstraintError(f"comb stroke {name} needs finite points, at least two per curve, "
                                     f"matching its curveVertexCounts", prim=where), problems)
        return []
    local = points @ to_mesh[:3, :3] + to_mesh[3, :3]
    pieces = np.split(local, np.cumsum(counts)[:-1])
    return [CombStroke(name if len(pieces) == 1 else f"{name}[{i}]", piece) for i, piece in enumerate(pieces)]
