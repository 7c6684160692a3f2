"""The preview's input: the world-space triangles and hair polylines of a stage, with one colour each."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ...errors import InputError
from ...mesh.geometry import point_normals
from ...mesh.topology import fan_triangulate
from ...schema import tokens
from .camera import affine

COLOR_MODES = ("type", "direction")

#: Colour of meshes without a displayColor and of curves without one (linear RGB).
DEFAULT_SKIN = (0.7, 0.66, 0.62)
DEFAULT_HAIR = (0.35, 0.25, 0.18)


@dataclass(frozen=True)
class Scene:
    """World-space geometry of a stage: triangles and hair polylines."""

    triangle_points: np.ndarray  # (m, 3, 3) world positions of each triangle's corners
    triangle_normals: np.ndarray  # (m, 3, 3) smooth normals at the corners
    triangle_color: np.ndarray  # (m, 3) linear RGB
    curve_points: np.ndarray  # (k, 3) all curve vertices
    curve_counts: np.ndarray  # (c,) vertices per curve
    curve_color: np.ndarray  # (c, 3) linear RGB per curve


def collect_scene(stage: Usd.Stage, time: Usd.TimeCode, color_by: str, guides: bool = False) -> Scene:
    """The visible meshes and curves of ``stage`` at ``time``, in world space.

    Parameters
    ----------
    color_by : one of :data:`COLOR_MODES`: how the curves are coloured (see ``render_preview``).
    guides : gather the guide-purpose curves instead of the render ones (meshes are gathered either way).

    Raises
    ------
    InputError
        A mesh's face counts and indices, or a curve's vertex counts, do not match its points.
    """
    xforms = UsdGeom.XformCache(time)
    meshes, curves = [], []
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):  # prims, not elements
        if not prim.IsA(UsdGeom.Mesh) and not prim.IsA(UsdGeom.BasisCurves):
            continue
        imageable = UsdGeom.Imageable(prim)
        purpose = imageable.ComputePurpose()
        is_guide = purpose == UsdGeom.Tokens.guide
        # A renderer's view: the full coat, never its viewport proxy.
        if (imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible or purpose == UsdGeom.Tokens.proxy
                or is_guide != (guides and prim.IsA(UsdGeom.BasisCurves))):
            continue
        points = np.asarray(UsdGeom.PointBased(prim).GetPointsAttr().Get(time) or [], dtype=np.float64)
        if len(points) == 0:
            continue
        matrix = np.asarray(xforms.GetLocalToWorldTransform(prim), dtype=np.float64)
        world = affine(points, matrix[:3, :3], matrix[3, :3])  # USD matrices act on row vectors
        if prim.IsA(UsdGeom.Mesh):
            meshes.append(_mesh_triangles(prim, world, time))
        else:
            curves.append(_curve_polylines(prim, world, time, color_by))
    if meshes:
        tri_points, tri_normals, tri_color = (np.concatenate(parts) for parts in zip(*meshes))
    else:
        tri_points, tri_normals, tri_color = np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3))
    if curves:
        curve_points, curve_counts, curve_color = (np.concatenate(parts) for parts in zip(*curves))
    else:
        curve_points, curve_counts, curve_color = np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3))
    return Scene(tri_points, tri_normals, tri_color, curve_points, curve_counts, curve_color)


def _display_color(prim: Usd.Prim, time: Usd.TimeCode, n_uniform: int, default) -> np.ndarray:
    """(n_uniform, 3) one colour per face/curve from a constant or uniform displayColor, else ``default``.

    Other interpolations are reduced to their first value: a preview needs one colour per element.
    """
    primvar = UsdGeom.Primvar(prim.GetAttribute(tokens.DISPLAY_COLOR))
    values = primvar.ComputeFlattened(time) if primvar else None
    if values is None or len(values) == 0:
        return np.tile(np.asarray(default, np.float64), (n_uniform, 1))
    values = np.asarray(values, dtype=np.float64).reshape(-1, 3)
    if primvar.GetInterpolation() == UsdGeom.Tokens.uniform and len(values) == n_uniform:
        return values
    return np.tile(values[0], (n_uniform, 1))


def _mesh_triangles(prim: Usd.Prim, world: np.ndarray, time: Usd.TimeCode):
    """(m, 3, 3) corners, (m, 3, 3) corner normals and (m, 3) colours of a mesh's fan triangles."""
    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if counts.sum() != len(indices) or (len(indices) and (indices.min() < 0 or indices.max() >= len(world))):
        raise InputError("faceVertexCounts and faceVertexIndices do not match the points",
                         prim=str(prim.GetPath()))
    tri_face, tri_corner = fan_triangulate(counts)
    triangles = indices[tri_corner]
    corners = world[triangles]
    # Two-sided lighting later makes the winding irrelevant.
    normals = point_normals(world, triangles)
    color = _display_color(prim, time, len(counts), DEFAULT_SKIN)[tri_face]
    return corners, normals[triangles], color


def _curve_polylines(prim: Usd.Prim, world: np.ndarray, time: Usd.TimeCode, color_by: str):
    """(k, 3) vertices, (c,) vertex counts and (c, 3) colours of a BasisCurves prim's curves."""
    counts = np.asarray(UsdGeom.BasisCurves(prim).GetCurveVertexCountsAttr().Get(time) or [], dtype=np.int64)
    if counts.sum() != len(world) or (counts < 0).any():
        raise InputError("curveVertexCounts do not add up to the number of points", prim=str(prim.GetPath()))
    if color_by == "type":
        color = _display_color(prim, time, len(counts), DEFAULT_HAIR)
    else:
        ends = np.cumsum(counts)
        has_points = counts > 0
        direction = np.zeros((len(counts), 3))
        first = ends[has_points] - counts[has_points]
        # A guide arrow's way is its first segment (tail → tip; it ends on a barb), a hair's root → tip.
        last = first + 1 if UsdGeom.Imageable(prim).ComputePurpose() == UsdGeom.Tokens.guide else ends[has_points] - 1
        direction[has_points] = world[last] - world[first]
        length = np.linalg.norm(direction, axis=1, keepdims=True)
        unit = np.divide(direction, length, out=np.zeros_like(direction), where=length > 0)
        color = 0.5 + 0.5 * unit
    return world, counts, color
