"""Local frames of the skin at bound points, and carrying bound geometry along a deforming skin."""

from __future__ import annotations

import numpy as np

from .geometry import normalize_rows, project_to_tangent, vertex_normals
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
    corners = mesh.triangles[triangle]
    weights = np.asarray(barycentric, dtype=np.float64)[:, :, None]
    p = mesh.points[corners]
    origin = np.sum(weights * p, axis=1)
    n = normalize_rows(np.sum(weights * normals[corners], axis=1))
    edge = p[:, 1] - p[:, 0]
    t = normalize_rows(project_to_tangent(edge, n), fallback=(1.0, 0.0, 0.0))
    b = np.cross(n, t)
    return origin, np.stack([t, b, n], axis=1)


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
    owner = np.repeat(np.arange(len(counts)), counts)
    origin, frame = posed
    moved = origin[owner] + np.einsum("pji,pj->pi", frame[owner], local)
    return moved.astype(np.float32)
