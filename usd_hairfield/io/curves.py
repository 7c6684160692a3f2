"""Write a coat as ``UsdGeom.BasisCurves`` (SPEC §5)."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from ..mesh.topology import TriMesh
from ..schema import tokens

#: Roots whose UV is computed at once (:func:`root_st`).
ST_BLOCK = 65_536


def root_binding(mesh: TriMesh, root_triangle: np.ndarray, root_barycentric: np.ndarray):
    """Roots in the authored mesh's terms.

    Returns
    -------
    face : (h,) int32 authored face of every root.
    corners : (h, 3) int32 mesh point indices of the root's triangle in the face's winding order.
    weights : (h, 3) float32 barycentric weights for those points.
    """
    # np.take gathers rows several times faster than indexing with an array.
    face_vertices = np.take(mesh.tri_corner, root_triangle, axis=0)
    weights = np.asarray(root_barycentric, dtype=np.float32)
    if mesh.left_handed:                                  # undo the flip of build_trimesh
        face_vertices, weights = face_vertices[:, [0, 2, 1]], weights[:, [0, 2, 1]]
    corners = np.take(mesh.face_vertex_indices, face_vertices).astype(np.int32)
    return np.take(mesh.tri_face, root_triangle).astype(np.int32), corners, weights


def curves_extent(points: np.ndarray, widths: np.ndarray) -> Vt.Vec3fArray:
    """The extent of curves: their points' bounds grown by half the widest width."""
    pad = 0.5 * float(widths.max()) if len(widths) else 0.0
    flat = np.ascontiguousarray(points).reshape(-1)
    # Per coordinate over a strided view: several times faster than min(axis=0) on (P, 3).
    low = np.array([flat[axis::3].min() for axis in range(3)]) - pad
    high = np.array([flat[axis::3].max() for axis in range(3)]) + pad
    return Vt.Vec3fArray([Gf.Vec3f(*map(float, low)), Gf.Vec3f(*map(float, high))])


def _uniform_primvar(primvars: UsdGeom.PrimvarsAPI, name: str, type_name, values, indices=None):
    primvar = primvars.CreatePrimvar(tokens.primvar_base(name), type_name, UsdGeom.Tokens.uniform)
    primvar.Set(values)
    if indices is not None:
        primvar.SetIndices(indices)
    return primvar


def define_curves(stage: Usd.Stage, path: str, coat, mesh: TriMesh, *, st: np.ndarray | None = None,
                  animated: bool = False) -> UsdGeom.BasisCurves:
    """Author one BasisCurves prim holding ``coat`` (a ``groom.Coat``) bound to ``mesh``.

    ``type = linear``, ``wrap = nonperiodic``: the first point of every curve is exactly its root and
    the sharp bends of zigzag and auchene hairs stay sharp in every renderer. When ``animated``, the
    caller authors points and extent as time samples with :func:`set_curve_points`.
    """
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreateBasisAttr(UsdGeom.Tokens.bezier)
    curves.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
    curves.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(coat.curve_vertex_counts, np.int32)))
    # np.asarray, not astype: the coat's arrays have the written types already, so no copy is made.
    widths = np.asarray(coat.widths, np.float32)
    curves.CreateWidthsAttr(Vt.FloatArray.FromNumpy(widths))
    curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    if not animated:
        set_curve_points(curves, coat.points, widths)

    primvars = UsdGeom.PrimvarsAPI(curves)
    # The type's name and colour are indexed primvars (one value per type, the type id of every
    # curve as the indices; SPEC §2.1: readers flatten them): a token per curve costs a registry
    # lookup per curve, the indices are a copy of hairTypeId.
    type_id = Vt.IntArray.FromNumpy(np.asarray(coat.type_id, np.int32))
    _uniform_primvar(primvars, tokens.HAIR_TYPE, Sdf.ValueTypeNames.TokenArray,
                     Vt.TokenArray(list(coat.type_names)), indices=type_id)
    _uniform_primvar(primvars, tokens.HAIR_TYPE_ID, Sdf.ValueTypeNames.IntArray, type_id)
    face, corners, weights = root_binding(mesh, coat.root_triangle, coat.root_barycentric)
    # The layer's copies replace the numpy ones at once: a chunk's are not all held to the end.
    face, corners, weights = (Vt.IntArray.FromNumpy(face), Vt.Vec3iArray.FromNumpy(corners),
                              Vt.Vec3fArray.FromNumpy(weights))
    _uniform_primvar(primvars, tokens.ROOT_FACE, Sdf.ValueTypeNames.IntArray, face)
    _uniform_primvar(primvars, tokens.ROOT_TRIANGLE, Sdf.ValueTypeNames.Int3Array, corners)
    _uniform_primvar(primvars, tokens.ROOT_BARYCENTRIC, Sdf.ValueTypeNames.Float3Array, weights)
    _uniform_primvar(primvars, tokens.ROOT_DIRECTION, Sdf.ValueTypeNames.Vector3fArray,
                     Vt.Vec3fArray.FromNumpy(np.asarray(coat.root_direction, np.float32)))
    _uniform_primvar(primvars, tokens.DISPLAY_COLOR, Sdf.ValueTypeNames.Color3fArray,
                     Vt.Vec3fArray.FromNumpy(np.asarray(coat.type_colors, dtype=np.float32)), indices=type_id)
    if st is not None:
        _uniform_primvar(primvars, tokens.ST, Sdf.ValueTypeNames.TexCoord2fArray,
                         Vt.Vec2fArray.FromNumpy(root_st(st, coat.root_triangle, coat.root_barycentric)))
    return curves


def root_st(st: np.ndarray, root_triangle: np.ndarray, root_barycentric: np.ndarray) -> np.ndarray:
    """(h, 2) float32 UV of every root: ``st`` (m, 3, 2) at the corners of its triangle, weighted.

    Computed :data:`ST_BLOCK` roots at a time: the corners' (h, 3, 2) float64 gathered at once
    would be the largest temporary of writing a chunk.
    """
    out = np.empty((len(root_triangle), 2), dtype=np.float32)
    for first in range(0, len(out), ST_BLOCK):
        rows = slice(first, first + ST_BLOCK)
        out[rows] = np.einsum("hc,hcd->hd", root_barycentric[rows], np.take(st, root_triangle[rows], axis=0))
    return out


def set_curve_points(curves: UsdGeom.BasisCurves, points: np.ndarray, widths: np.ndarray,
                     time=Usd.TimeCode.Default()) -> None:
    """Author ``points`` and ``extent`` at ``time`` (the default time when not animated)."""
    points = np.ascontiguousarray(points, dtype=np.float32)
    curves.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points), time)
    curves.GetExtentAttr().Set(curves_extent(points, widths), time)
