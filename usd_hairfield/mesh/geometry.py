"""Per-triangle and per-vertex geometry of a :class:`TriMesh` (plain numpy, scene units)."""

from __future__ import annotations

import numpy as np

from ..memo import PerObject
from .topology import TriMesh

#: Triangles whose area is below this fraction of the mean triangle area are degenerate: the field
#: stage leaves them out of the operators and the groom stage grows no root on them.
DEGENERATE_AREA_FRACTION = 1e-10


#: Triangle areas of the meshes alive, computed once each: the field and groom stages ask for them
#: many times (seven times in one solve with edge constraints; 0.26 s each at 1.3M triangles).
_AREAS = PerObject()


def triangle_cross(mesh: TriMesh) -> np.ndarray:
    """(m, 3) ``(p1 - p0) × (p2 - p0)``: twice the area times the unit normal."""
    p0, p1, p2 = triangle_corners(mesh)
    return np.cross(p1 - p0, p2 - p0)


def triangle_corners(mesh: TriMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (m, 3) positions of every triangle's corners 0, 1 and 2: three contiguous arrays."""
    return tuple(mesh.points[mesh.triangles[:, k]] for k in range(3))


#: Contiguous columns of the per-vertex arrays blended at triangle corners (:func:`corner_blend`).
_COLUMNS = PerObject()


def corner_blend(owner, name: str, corners: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(h, d) float64 ``Σ_k weights[:, k] · values[corners[:, k]]`` of the per-vertex array
    ``values = getattr(owner, name)`` (n, d) (a mesh's ``points``, a field's ``vertex_normals``):
    its values at the corners ``corners`` (h, 3) of points with barycentric ``weights`` (h, 3).

    Axis by axis, from the array's columns made contiguous once per owner (whose arrays do not
    change): no (h, 3, d) gathered temporary, which cost more than the sums, and the same sums in
    the same order as ``einsum("hk,hki->hi")`` over that gather (the same bits).
    """
    columns = _COLUMNS.get(owner, lambda: np.ascontiguousarray(
        np.asarray(getattr(owner, name), dtype=np.float64).T), name)
    index = [np.take(corners, k, axis=1) for k in range(3)]
    weight = [np.take(weights, k, axis=1) for k in range(3)]
    out = np.empty((len(corners), len(columns)))
    for axis, column in enumerate(columns):
        out[:, axis] = (weight[0] * np.take(column, index[0]) + weight[1] * np.take(column, index[1])
                        + weight[2] * np.take(column, index[2]))
    return out


def triangle_areas(mesh: TriMesh) -> np.ndarray:
    """(m,) triangle areas in scene units² (read-only: computed once per mesh)."""
    def build() -> np.ndarray:
        areas = 0.5 * np.linalg.norm(triangle_cross(mesh), axis=1)
        areas.flags.writeable = False
        return areas

    return _AREAS.get(mesh, build)


def median_edge_length(mesh: TriMesh) -> float:
    """The mesh's median edge length, scene units (1 without edges; computed once per mesh): the
    scale of the mesh's own resolution, for arrows, sampling steps and thresholds."""
    def build() -> float:
        edge = mesh.points[mesh.edges[:, 1]] - mesh.points[mesh.edges[:, 0]]
        return float(np.median(np.linalg.norm(edge, axis=1))) if len(edge) else 1.0

    return _MEDIAN_EDGES.get(mesh, build)


_MEDIAN_EDGES = PerObject()


def resample_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    """(k, 3) the polyline ``points`` at equal arc-length steps of at most ``spacing``, its ends
    included; a polyline of one point or of zero length is its first point."""
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    if len(points) < 2 or arc[-1] <= 0:
        return points[:1]
    steps = np.linspace(0.0, arc[-1], int(np.ceil(arc[-1] / max(spacing, 1e-300))) + 1)
    return np.stack([np.interp(steps, arc, points[:, k]) for k in range(3)], axis=1)


def valid_triangles(mesh: TriMesh, areas: np.ndarray | None = None) -> np.ndarray:
    """(m,) bool, triangles with a usable (finite, non-negligible) area."""
    areas = triangle_areas(mesh) if areas is None else areas
    finite = np.isfinite(areas)
    if not finite.any():
        return finite
    return finite & (areas > DEGENERATE_AREA_FRACTION * areas[finite].mean())


def triangle_normals(mesh: TriMesh) -> np.ndarray:
    """(m, 3) unit normals (zero for degenerate triangles)."""
    cross = triangle_cross(mesh)
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    return np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)


def vertex_normals(mesh: TriMesh) -> np.ndarray:
    """(n, 3) unit area-weighted vertex normals, the smooth normal of the skin.

    Points without a usable triangle get ``(0, 0, 1)`` so that the result is always finite.
    """
    return point_normals(mesh.points, mesh.triangles)


def point_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(n, 3) unit area-weighted normals of any triangle soup (no manifold or topology needed).

    Parameters
    ----------
    points : (n, 3) float array.
    triangles : (m, 3) int array of point indices.
    """
    p = points[triangles]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    cross[~np.isfinite(cross).all(axis=1)] = 0.0
    sums = np.zeros(points.shape, dtype=np.float64)
    for corner in range(3):
        np.add.at(sums, triangles[:, corner], cross)
    return normalize_rows(sums, fallback=(0.0, 0.0, 1.0))


def row_norms(vectors: np.ndarray) -> np.ndarray:
    """(...,) Euclidean length of every row (last axis) of ``vectors``.

    One fused multiply-add pass (``einsum``): several times faster than ``np.linalg.norm`` on
    (h, 3) arrays, and the same to within a rounding step.
    """
    return np.sqrt(np.einsum("...i,...i->...", vectors, vectors))


def project_to_tangent(vectors: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(h, 3) ``vectors`` with their component along the unit ``normals`` (h, 3) removed."""
    along = np.einsum("hi,hi->h", vectors, normals)
    # Column by column into one array: an (h, 1) × (h, 3) product runs over rows of 3 and costs
    # three times as much.
    out = np.empty(normals.shape, dtype=np.result_type(vectors, normals, along))
    for axis in range(normals.shape[-1]):
        np.multiply(along, normals[:, axis], out=out[:, axis])
    return np.subtract(vectors, out, out=out)


def normalize_rows(vectors: np.ndarray, fallback=(0.0, 0.0, 1.0), tiny: float = 0.0) -> np.ndarray:
    """Rows scaled to unit length; rows of length ``<= tiny`` (or not finite) become ``fallback``."""
    vectors = np.asarray(vectors)
    length = row_norms(vectors)[..., None]
    ok = (length > tiny) & np.isfinite(length)
    if ok.all():
        return vectors / length
    out = vectors / np.where(ok, length, 1.0)
    out[~ok[..., 0]] = np.asarray(fallback, dtype=vectors.dtype)
    return out


def component_areas(mesh: TriMesh, areas: np.ndarray | None = None) -> np.ndarray:
    """(n_components,) surface area of every connected component, scene units²."""
    areas = triangle_areas(mesh) if areas is None else areas
    return np.bincount(mesh.triangle_component, weights=np.nan_to_num(areas), minlength=mesh.n_components)
