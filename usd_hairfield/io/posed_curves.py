"""The curves of a deforming mesh: their points on every time sample, each hair carried by the skin."""

from __future__ import annotations

from pxr import Usd, UsdGeom

from ..mesh.frames import follow_skin, skin_frames
from ..mesh.geometry import vertex_normals
from ..mesh.read import MeshInput, read_points
from ..mesh.topology import TriMesh
from .curves import set_curve_points


def mesh_poses(prim: Usd.Prim, source: MeshInput) -> list:
    """``(time, posed mesh, its vertex normals)`` for every time sample of a deforming mesh.

    Empty for a static mesh grown in place. A mesh whose rest pose came from ``primvars:rest`` but
    whose points are static is posed once, at the default time.
    """
    times = list(source.point_times)
    if not times and not source.uses_rest_primvar:
        return []
    codes = [Usd.TimeCode(t) for t in times] or [Usd.TimeCode.Default()]
    poses = []
    for code in codes:
        posed = source.mesh.with_points(read_points(prim, code))
        poses.append((code, posed, vertex_normals(posed)))
    return poses


def pose_curves(curves: UsdGeom.BasisCurves, coat, rest_mesh: TriMesh, poses: list) -> None:
    """Author the curves' points on every pose of :func:`mesh_poses` (``coat``: a ``groom.Coat``)."""
    if not poses:
        return
    rest = skin_frames(rest_mesh, coat.root_triangle, coat.root_barycentric)
    for code, posed, normals in poses:
        frames = skin_frames(posed, coat.root_triangle, coat.root_barycentric, normals)
        points = follow_skin(coat.points, coat.curve_vertex_counts, rest, frames)
        set_curve_points(curves, points, coat.widths, code)
