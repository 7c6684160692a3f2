"""The ``field`` guide curves (SPEC §5): arrows of the interpolated field and the constraint sites.

usdview shows them with "Display Guide"; they never render (``purpose = "guide"``). Arrows are
coloured by field strength (blue weak → red strong); constraint sites are marked: sources green,
sinks magenta (a star at the point), edge constraints yellow (the edge, with an arrow head in the
constrained direction), vortices cyan (a loop around the face's centre, turning its way), comb
strokes orange (their path on the skin, with an arrow head at the end they comb towards).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, Vt

from ..field.constraints import FieldConstraints
from ..mesh.geometry import median_edge_length, normalize_rows, project_to_tangent
from ..mesh.topology import TriMesh
from .curves import set_curve_points

#: At most this many field arrows per mesh (a subsample of the vertices beyond it).
MAX_ARROWS = 20000
WEAK, STRONG = np.array([0.15, 0.35, 1.0]), np.array([1.0, 0.2, 0.1])
SOURCE, SINK, EDGE, VORTEX, COMB = (np.array(c) for c in ((0.1, 0.9, 0.2), (0.9, 0.1, 0.9), (1.0, 0.9, 0.1),
                                                          (0.1, 0.9, 0.9), (1.0, 0.45, 0.05)))


@dataclass(frozen=True, eq=False)
class Guides:
    """Linear polylines: ``points`` (P, 3), ``counts`` (g,), ``colors`` (g, 3), ``width`` scene units."""

    points: np.ndarray
    counts: np.ndarray
    colors: np.ndarray
    width: float


def field_guides(mesh: TriMesh, vertex_vectors: np.ndarray, vertex_normals: np.ndarray,
                 constraints: FieldConstraints | None = None, comb_paths=()) -> Guides:
    """Arrows at (up to :data:`MAX_ARROWS`) mesh points, markers at the constraint sites and the
    comb strokes' ``comb_paths`` ((k, 3) polylines on the skin)."""
    size = 0.6 * median_edge_length(mesh)
    used = np.unique(mesh.triangles)
    if len(used) > MAX_ARROWS:
        used = used[np.linspace(0, len(used) - 1, MAX_ARROWS).astype(np.int64)]
    normals = vertex_normals[used]
    vectors = project_to_tangent(vertex_vectors[used], normals)
    magnitude = np.linalg.norm(vectors, axis=1)
    scale = np.percentile(magnitude, 95) if magnitude.size else 0.0
    strength = np.clip(magnitude / scale, 0.0, 1.0)[:, None] if scale > 0 else np.zeros((len(used), 1))
    parts = [_arrows(mesh.points[used], normalize_rows(vectors) * size, normals,
                     (1.0 - strength) * WEAK + strength * STRONG)]
    if constraints is not None:
        parts += _markers(mesh, vertex_normals, constraints, size)
    parts += [_stroke(path, mesh, vertex_normals, size) for path in comb_paths if len(path) >= 2]
    points, counts, colors = (np.concatenate(p) for p in zip(*parts))
    return Guides(points, counts, colors, 0.05 * size)


def _arrows(origins, vectors, normals, colors):
    """Each arrow one polyline: tail → tip → left barb, then back through the tip to the right barb."""
    tips = origins + vectors
    side = 0.25 * np.cross(normals, vectors)
    back = tips - 0.35 * vectors
    points = np.stack([origins, tips, back + side, tips, back - side], axis=1).reshape(-1, 3)
    return points, np.full(len(origins), 5), colors


def _stroke(path: np.ndarray, mesh: TriMesh, vertex_normals: np.ndarray, size: float):
    """A comb stroke: its path on the skin, then an arrow head at its end (the way it combs)."""
    end = path[-1]
    step = end - path[:-1]
    before = np.flatnonzero(np.linalg.norm(step, axis=1) >= 0.5 * size)
    vector = normalize_rows(step[before[-1] if before.size else 0][None])[0] * 0.7 * size
    normal = vertex_normals[np.argmin(np.linalg.norm(mesh.points - end, axis=1))]
    side = 0.4 * np.cross(normal, vector)
    head = np.array([end - vector + side, end, end - vector - side])
    return np.concatenate([path, head]), np.array([len(path), 3]), np.tile(COMB, (2, 1))


def _markers(mesh: TriMesh, vertex_normals: np.ndarray, constraints: FieldConstraints,
             size: float) -> list:
    parts = []
    sites = np.flatnonzero(constraints.vertex)
    if sites.size:  # a three-armed star lying on the skin at each source/sink
        centre, normal = mesh.points[sites], vertex_normals[sites]
        helper = np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        first = normalize_rows(np.cross(normal, helper))
        second = np.cross(normal, first)
        angles = np.array([0.0, np.pi / 3, 2 * np.pi / 3])
        arm = 0.5 * size * (np.cos(angles)[None, :, None] * first[:, None]
                            + np.sin(angles)[None, :, None] * second[:, None])
        points = np.stack([centre[:, None] - arm, centre[:, None] + arm], axis=2).reshape(-1, 3)
        colors = np.where((constraints.vertex[sites] < 0)[:, None], SOURCE, SINK)
        parts.append((points, np.full(3 * len(sites), 2), np.repeat(colors, 3, axis=0)))
    edges = np.flatnonzero((constraints.edge_weight > 0) & (constraints.edge_value != 0))
    if edges.size:  # the edge itself, its head at the end the field is asked to run to
        tail, head = mesh.points[mesh.edges[edges, 0]], mesh.points[mesh.edges[edges, 1]]
        along = (constraints.edge_value[edges] > 0)[:, None]
        start, end = np.where(along, tail, head), np.where(along, head, tail)
        parts.append((np.stack([start, end], 1).reshape(-1, 3), np.full(len(edges), 2),
                      np.tile(EDGE, (len(edges), 1))))
    vortices = np.flatnonzero(constraints.triangle)
    if vortices.size:  # a loop around the triangle's centre, wound the way the vortex turns
        corners = mesh.points[mesh.triangles[vortices]]
        centre = corners.mean(axis=1, keepdims=True)
        loop = centre + 0.5 * (corners - centre)
        turning = constraints.triangle[vortices] > 0
        loop = np.where(turning[:, None, None], loop, loop[:, ::-1])
        loop = np.concatenate([loop, loop[:, :1]], axis=1)
        parts.append((loop.reshape(-1, 3), np.full(len(vortices), 4), np.tile(VORTEX, (len(vortices), 1))))
    return parts


def define_guides(stage: Usd.Stage, path: str, guides: Guides) -> UsdGeom.BasisCurves:
    """Author the guides as a linear BasisCurves with ``purpose = guide`` and uniform colours."""
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
    curves.CreatePurposeAttr(UsdGeom.Tokens.guide)
    curves.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(guides.counts.astype(np.int32)))
    widths = np.full(len(guides.points), guides.width, dtype=np.float32)
    curves.CreateWidthsAttr(Vt.FloatArray.FromNumpy(widths))
    curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    set_curve_points(curves, guides.points, widths)
    curves.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform).Set(
        Vt.Vec3fArray.FromNumpy(guides.colors.astype(np.float32)))
    return curves
