"""``add_comb``: a comb stroke drawn beside the mesh and targeted by its ``rel hairfield:combs``."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt

from ..errors import InputError
from ..io.curves import set_curve_points
from ..io.guides import COMB
from ..mesh.read import read_rest_pose
from ..schema import tokens
from .prims import where, with_hair_field


def add_comb(mesh_prim: Usd.Prim, points, *, name: str | None = None) -> Usd.Prim:
    """Author one comb stroke through ``points`` ((k, 3), the mesh's local space, first to last).

    The stroke is a linear ``BasisCurves`` with ``purpose = guide`` (it never renders) under the
    Xform ``<mesh>_combs`` beside the mesh, named ``name`` or ``stroke_000``, ``stroke_001``, …; its
    points are placed so that it lies where given at the mesh's rest pose, and the mesh's
    ``hairfield:combs`` gets it as a target (HairFieldAPI is applied if needed). It may float a
    little above the skin: processing lays it on the skin.

    Returns
    -------
    The stroke's prim.

    Raises
    ------
    InputError
        The prim is not a Mesh, fewer than two points or non-finite ones, or ``name`` is taken or
        not a valid prim name; nothing is authored then.
    """
    prim, at = mesh_prim, where(mesh_prim)
    with_hair_field(prim)
    try:
        local = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        local = np.zeros((0, 3))
    if local.ndim != 2 or local.shape[1:] != (3,) or len(local) < 2 or not np.isfinite(local).all():
        raise InputError("a comb stroke needs at least two finite (x, y, z) points", prim=at)
    stage = prim.GetStage()
    group_path = prim.GetPath().GetParentPath().AppendChild(prim.GetName() + tokens.COMBS_SUFFIX)
    group = stage.GetPrimAtPath(group_path)
    if name is None:
        taken = {child.GetName() for child in group.GetChildren()} if group else set()
        name = next(f"stroke_{i:03d}" for i in range(len(taken) + 1) if f"stroke_{i:03d}" not in taken)
    if not Sdf.Path.IsValidIdentifier(name) or (group and group.GetChild(name)):
        raise InputError(f"a comb stroke cannot be named {name!r} (taken, or not a prim name)", prim=at)
    time = read_rest_pose(prim, problems=[]).time
    group = UsdGeom.Xform.Define(stage, group_path)
    to_group = (np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time))
                @ np.linalg.inv(np.asarray(group.ComputeLocalToWorldTransform(time))))
    in_group = local @ to_group[:3, :3] + to_group[3, :3]
    stroke = UsdGeom.BasisCurves.Define(stage, group_path.AppendChild(name))
    stroke.CreateTypeAttr(UsdGeom.Tokens.linear)
    stroke.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
    stroke.CreatePurposeAttr(UsdGeom.Tokens.guide)
    stroke.CreateCurveVertexCountsAttr(Vt.IntArray([len(in_group)]))
    width = 0.005 * float(np.linalg.norm(np.ptp(in_group, axis=0))) or 1e-3
    widths = np.full(len(in_group), width, dtype=np.float32)
    stroke.CreateWidthsAttr(Vt.FloatArray.FromNumpy(widths))
    stroke.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    stroke.CreatePointsAttr()
    set_curve_points(stroke, in_group, widths)
    stroke.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([tuple(map(float, COMB))]))
    prim.CreateRelationship(tokens.COMBS, custom=False).AddTarget(stroke.GetPath())
    return stroke.GetPrim()
