"""Local frames of the skin at bound points, and carrying bound geometry along a deforming skin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import vertex_normals
from .topology import TriMesh


def skin_frames(mesh: TriMesh, triangle: np.ndarray, barycentric: np.ndarray,
                normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Position and orthonormal frame of the skin at bound points.

    Parameters
    ----------
    mesh : the skin at one pose.
    triangle : (h,) int, index into ``mesh.triangles``.
    barycentric : (h, 3) float, weights of the triangle's corners.
    normals : (n, 3) vertex normals of this pose (computed when omitted).

    Returns
    -------
    origin : (h, 3) float64, the bound points, scene units.
    frame : (h, 3, 3) float64, rows ``T, B, N``: ``N`` the smooth normal, ``T`` the triangle's first
        edge projected onto the tangent plane, ``B = N × T``. The frame turns with the skin.
    """
    normals = vertex_normals(mesh) if normals is None else normals
    rows = _frame_rows(mesh.points.T, np.asarray(normals, dtype=np.float64).T, mesh.triangles[triangle].T,
                       np.asarray(barycentric, dtype=np.float64).T)
    return rows[0].T, rows[1:].transpose(2, 0, 1)


def _frame_rows(points: np.ndarray, normals: np.ndarray, corners: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(4, 3, h) origin, ``T``, ``B``, ``N`` of :func:`skin_frames`, coordinate-major, in ``points``' dtype.

    ``points`` and ``normals`` are (3, n), ``corners`` (3, h) mesh point indices, ``weights`` (3, h).
    Coordinate-major arrays keep every operation on long contiguous rows, and every sum is written
    out term by term (no reductions), so the bytes do not depend on the machine's vector width.
    """
    p = [points[:, corners[c]] for c in range(3)]
    origin = weights[0] * p[0] + weights[1] * p[1] + weights[2] * p[2]
    normal = _unit(weights[0] * normals[:, corners[0]] + weights[1] * normals[:, corners[1]]
                   + weights[2] * normals[:, corners[2]], 2)
    edge = p[1] - p[0]
    tangent = _unit(edge - _dot(edge, normal) * normal, 0)
    return np.stack([origin, tangent, _cross(normal, tangent), normal])


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _unit(vectors: np.ndarray, fallback_axis: int) -> np.ndarray:
    """(3, h) ``vectors`` scaled to unit length; zero or non-finite ones become that axis."""
    length = np.sqrt(_dot(vectors, vectors))
    ok = (length > 0) & np.isfinite(length)
    if ok.all():
        return vectors / length
    out = vectors / np.where(ok, length, 1.0)
    out[:, ~ok] = 0.0
    out[fallback_axis, ~ok] = 1.0
    return out


def _place(rows: np.ndarray, counts: np.ndarray, local: np.ndarray) -> np.ndarray:
    """(P, 3) float32 points at ``local`` (3, P) coordinates in the frames ``rows`` (4, 3, h) of
    their curves (``counts`` points each)."""
    per_point = np.repeat(rows.reshape(12, -1), counts, axis=1)  # origin, T, B, N of every point
    out = np.empty((local.shape[1], 3), dtype=np.float32)
    for axis in range(3):
        moved = per_point[axis] + local[0] * per_point[3 + axis]
        moved += local[1] * per_point[6 + axis]
        moved += local[2] * per_point[9 + axis]
        out[:, axis] = moved
    return out


def follow_skin(points: np.ndarray, counts: np.ndarray, rest: tuple[np.ndarray, np.ndarray],
                posed: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Move curves bound at their roots from the rest skin to a posed skin.

    Every curve keeps its shape in the skin's local frame at its root: the root follows the skin
    exactly, the rest of the hair turns with the skin's normal and tangent there.

    Parameters
    ----------
    points : (P, 3) curve points at rest, scene units.
    counts : (h,) points per curve.
    rest, posed : ``(origin, frame)`` of :func:`skin_frames` for the rest and the posed skin.

    Returns
    -------
    (P, 3) float32 posed points.
    """
    return from_skin_local(to_skin_local(points, counts, rest), counts, posed)


def to_skin_local(points: np.ndarray, counts: np.ndarray, rest: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(P, 3) float64 curve points in the skin's frame at their curve's root (see :func:`follow_skin`)."""
    owner = np.repeat(np.arange(len(counts)), counts)
    origin, frame = rest
    return np.einsum("pij,pj->pi", frame[owner], points - origin[owner])


def from_skin_local(local: np.ndarray, counts: np.ndarray, posed: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(P, 3) float32 points of :func:`to_skin_local` coordinates on a posed skin."""
    origin, frame = posed
    rows = np.concatenate([origin.T[None], frame.transpose(1, 2, 0)])
    return _place(rows, counts, np.asarray(local).T)


@dataclass(frozen=True, eq=False)
class SkinBoundCurves:
    """Curves bound at their roots to a skin, ready to be posed frame after frame (picklable).

    What the rest pose fixes is computed once (:meth:`at_rest`): the roots' corners and weights and
    every point in the skin's frame at its root, in float32 (a pose is accurate to about 1e-7 of the
    skin's size) and coordinate-major, as :meth:`pose` uses them.

    Attributes
    ----------
    corners : (3, h) intp mesh point indices of every root's triangle.
    weights : (3, h) float32 barycentric weights of those corners.
    counts : (h,) points per curve.
    local : (3, P) float32 curve points in their root's skin frame.
    """

    corners: np.ndarray
    weights: np.ndarray
    counts: np.ndarray
    local: np.ndarray

    @classmethod
    def at_rest(cls, mesh: TriMesh, points: np.ndarray, counts: np.ndarray, triangle: np.ndarray,
                barycentric: np.ndarray, normals: np.ndarray | None = None) -> "SkinBoundCurves":
        """Bind curves (``points`` (P, 3) at rest, ``counts`` per curve) rooted on ``mesh`` at rest."""
        local = to_skin_local(points, counts, skin_frames(mesh, triangle, barycentric, normals))
        return cls(np.ascontiguousarray(mesh.triangles[triangle].T, dtype=np.intp),
                   np.ascontiguousarray(np.asarray(barycentric).T, dtype=np.float32), np.asarray(counts),
                   np.ascontiguousarray(local.T, dtype=np.float32))

    def pose(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(P, 3) float32 curve points on the skin posed at ``points`` (n, 3) with vertex ``normals``."""
        rows = _frame_rows(np.ascontiguousarray(points.T, dtype=np.float32),
                           np.ascontiguousarray(normals.T, dtype=np.float32), self.corners, self.weights)
        return _place(rows, self.counts, self.local)
