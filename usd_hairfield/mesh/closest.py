"""Closest points on a triangle mesh: for placing constraints by position and laying strokes on the skin."""

from __future__ import annotations

import numpy as np

from .topology import TriMesh

#: Query × triangle pairs evaluated at once (bounds the memory of a brute-force search).
PAIRS_PER_BLOCK = 2_000_000


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(..., 3) the point of each triangle ``abc`` closest to ``p`` (all broadcast, (..., 3)).

    Ericson, *Real-Time Collision Detection* (2005), §5.1.5: the Voronoi region of ``p`` among the
    triangle's corners, edges and face, decided from the barycentric signs; degenerate triangles get
    the closest of their corners and edges' points where the face formula divides by zero.
    """
    p, a, b, c = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (p, a, b, c)))
    ab, ac, ap = b - a, c - a, p - a

    def dot(u, v):
        return np.einsum("...k,...k->...", u, v)

    d1, d2 = dot(ab, ap), dot(ac, ap)
    bp, cp = p - b, p - c
    d3, d4, d5, d6 = dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denominator = va + vb + vc
        v, w = vb / denominator, vc / denominator
        face = a + v[..., None] * ab + w[..., None] * ac
        on_ab = a + np.clip(d1 / (d1 - d3), 0, 1)[..., None] * ab
        on_ac = a + np.clip(d2 / (d2 - d6), 0, 1)[..., None] * ac
        on_bc = b + np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)[..., None] * (c - b)
    out = face
    # Ericson's tests in reverse: a later one wins, as his earlier returns do.
    regions = (((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), on_bc), ((vb <= 0) & (d2 >= 0) & (d6 <= 0), on_ac),
               ((d6 >= 0) & (d5 <= d6), c), ((vc <= 0) & (d1 >= 0) & (d3 <= 0), on_ab),
               ((d3 >= 0) & (d4 <= d3), b), ((d1 <= 0) & (d2 <= 0), a))
    for inside, point in regions:
        out = np.where(inside[..., None], point, out)
    bad = ~np.isfinite(out).all(axis=-1)
    if bad.any():   # a zero-area triangle: the nearest of its three corners is close enough
        corners = np.stack([a[bad], b[bad], c[bad]], axis=-2)
        nearest = np.argmin(np.linalg.norm(corners - p[bad][..., None, :], axis=-1), axis=-1)
        out[bad] = np.take_along_axis(corners, nearest[..., None, None], axis=-2)[..., 0, :]
    return out


def nearest_on_mesh(mesh: TriMesh, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The closest skin point of every query, over every triangle (exact; in blocks of queries).

    Each triangle's bounding sphere about its centroid bounds its distance from below, and the
    nearest centroid (a point of its triangle) bounds the answer from above: only the triangles
    whose lower bound is below that are measured exactly, a few per query on a fine mesh.

    Parameters
    ----------
    queries : (k, 3) mesh-local positions.

    Returns
    -------
    triangle : (k,) int64 index into ``mesh.triangles`` of the triangle holding the closest point.
    closest : (k, 3) float64 that point.
    """
    queries = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    corners = mesh.points[mesh.triangles]
    centroid = corners.mean(axis=1)
    radius = np.linalg.norm(corners - centroid[:, None], axis=2).max(axis=1)
    block = max(1, PAIRS_PER_BLOCK // max(len(corners), 1))
    triangle = np.zeros(len(queries), dtype=np.int64)
    closest = np.zeros((len(queries), 3))
    for start in range(0, len(queries), block):
        q = queries[start:start + block]
        to_centroid = np.sqrt(np.maximum((q ** 2).sum(1)[:, None] + (centroid ** 2).sum(1)[None]
                                         - 2.0 * q @ centroid.T, 0.0))
        bound = to_centroid.min(axis=1) * (1 + 1e-9) + 1e-12
        row, candidate = np.nonzero(to_centroid - radius[None] <= bound[:, None])   # sorted by row
        points = closest_on_triangles(q[row], *(corners[candidate, k] for k in range(3)))
        distance = np.einsum("pk,pk->p", points - q[row], points - q[row])
        first = np.flatnonzero(np.r_[True, row[1:] != row[:-1]])
        order = np.lexsort((distance, row))          # by query, nearest first
        best = order[first]
        triangle[start:start + len(q)] = candidate[best]
        closest[start:start + len(q)] = points[best]
    return triangle, closest


def nearest_points(points: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """(k,) int64 index of the point of ``points`` (n, 3) nearest to each query (k, 3), in blocks."""
    queries = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    block = max(1, PAIRS_PER_BLOCK // max(len(points), 1))
    return np.concatenate([np.argmin(((points[None] - queries[start:start + block, None]) ** 2).sum(-1), axis=1)
                           for start in range(0, len(queries), block)] or [np.zeros(0, np.int64)])
