"""The direction map's tangent frame ``(T, B)`` on a mesh with UVs, and the field's components on it.

``T`` is ``∂P/∂u`` of the triangle a point lies on, projected onto the tangent plane of the smooth
normal ``N`` there and normalised; ``B = N × T`` (the convention of :mod:`usd_hairfield.io.maps`).
"""

from __future__ import annotations

import numpy as np

from ..mesh.geometry import normalize_rows, project_to_tangent, vertex_normals
from ..mesh.topology import TriMesh


def tangent_frames(mesh: TriMesh, st: np.ndarray, triangle: np.ndarray, barycentric: np.ndarray,
                   normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The map's tangent frame ``(T, B)`` at points of the mesh (the convention of the module).

    Parameters
    ----------
    mesh : TriMesh.
    st : (m, 3, 2) float array, the UV of every triangle corner.
    triangle : (h,) int array, the triangle of each point.
    barycentric : (h, 3) float array, the point's weights for that triangle's corners.
    normals : (h, 3) float array, unit smooth normals at the points (``field.normals``); default the
        barycentric blend of the mesh's area-weighted vertex normals.

    Returns
    -------
    T, B : (h, 3) float64 unit vectors, mesh-local. ``T`` is ``∂P/∂u`` projected onto the plane normal
        to ``normals``; where it vanishes (degenerate UVs, or ``u`` constant along the triangle) ``T``
        is ``∂P/∂v × N``, then any unit vector normal to ``N``. ``B = N × T``.
    """
    triangle = np.asarray(triangle, dtype=np.int64)
    barycentric = np.asarray(barycentric, dtype=np.float64)
    if normals is None:
        normals = np.einsum("hk,hkj->hj", barycentric, vertex_normals(mesh)[mesh.triangles[triangle]])
    normal = normalize_rows(np.asarray(normals, dtype=np.float64))
    dpdu, dpdv = _uv_derivatives(mesh, np.asarray(st, dtype=np.float64))
    tangent = project_to_tangent(dpdu[triangle], normal)
    tiny = _tiny_length(mesh)
    missing = np.linalg.norm(tangent, axis=1) <= tiny
    tangent[missing] = np.cross(project_to_tangent(dpdv[triangle[missing]], normal[missing]), normal[missing])
    missing = np.linalg.norm(tangent, axis=1) <= tiny
    # Any axis not parallel to N gives a tangent; pick the world axis least aligned with it.
    axis = np.eye(3)[np.argmin(np.abs(normal[missing]), axis=1)]
    tangent[missing] = project_to_tangent(axis, normal[missing])
    tangent = normalize_rows(tangent, fallback=(1.0, 0.0, 0.0))
    return tangent, np.cross(normal, tangent)


def field_on_frame(mesh, st, field, tri, bary) -> np.ndarray:
    """(k, 2) the unit field direction's components on (T, B) at the given points."""
    direction = np.asarray(field.directions(mesh, tri, bary), dtype=np.float64)
    normal = np.asarray(field.normals(mesh, tri, bary), dtype=np.float64)
    tangent, bitangent = tangent_frames(mesh, st, tri, bary, normal)
    rg = np.stack([np.einsum("kj,kj->k", direction, tangent),
                   np.einsum("kj,kj->k", direction, bitangent)], axis=1)
    rg[~np.isfinite(rg).all(axis=1)] = 0.0
    # A direction along the normal has no tangential part: fall back to T rather than write zero.
    return normalize_rows(rg, fallback=(1.0, 0.0), tiny=1e-12)


def _uv_derivatives(mesh: TriMesh, st: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3) ``∂P/∂u`` and ``∂P/∂v`` of every triangle, scene units per UV unit (zero where the UVs are
    degenerate)."""
    p = mesh.points[mesh.triangles]
    dp1, dp2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    du1, dv1 = (st[:, 1] - st[:, 0]).T
    du2, dv2 = (st[:, 2] - st[:, 0]).T
    det = du1 * dv2 - du2 * dv1
    ok = np.isfinite(det) & (np.abs(det) > 1e-30)
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)[:, None]
    dpdu = (dv2[:, None] * dp1 - dv1[:, None] * dp2) * inv
    dpdv = (du1[:, None] * dp2 - du2[:, None] * dp1) * inv
    return np.nan_to_num(dpdu), np.nan_to_num(dpdv)


def _tiny_length(mesh: TriMesh) -> float:
    """A length below which a UV derivative is numerically zero for this mesh (scene units per UV)."""
    return 1e-9 * max(float(np.ptp(mesh.points, axis=0).max()), 1e-30)
