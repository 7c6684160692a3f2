"""Walking points' feet across the skin, triangle to triangle (plain numpy, vectorised over points).

A point above the skin has its *foot* on the triangle below it: the point projected onto the
triangle's plane, inside the triangle. From a triangle near the foot (the previous foot of the same
hair, the root's triangle at first) the walk moves across the edge of the most negative barycentric
weight until the projection lies inside — a few moves for a step of a hair, never a search of the
whole mesh. The faces are the skin (SPEC §9): heights are measured over the faces' planes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..memo import PerObject
from ..mesh.geometry import triangle_normals
from ..mesh.topology import TriMesh

#: Barycentric weights above −this count as inside a triangle (the walk stops there).
INSIDE = 1e-9


@dataclass(frozen=True, eq=False)
class SkinWalk:
    """Per-triangle data for walking feet across the skin (float64, scene units).

    Attributes
    ----------
    origin : (m, 3) corner 0 of every triangle.
    dual1, dual2 : (m, 3) the dual basis of the edges to corners 1 and 2: the barycentric weights
        of corners 1 and 2 of a point ``q`` projected onto the triangle's plane are
        ``(q − origin)·dual1`` and ``(q − origin)·dual2`` (0 on degenerate triangles).
    face_normal : (m, 3) unit normals of the faces (their front side).
    neighbour : (m, 3) the triangle across the edge opposite each corner, -1 on a border.
    concave : (m, 3) bool, that triangle rises over this one's plane (the edge is a valley).
    """

    origin: np.ndarray
    dual1: np.ndarray
    dual2: np.ndarray
    face_normal: np.ndarray
    neighbour: np.ndarray
    concave: np.ndarray

    @classmethod
    def of(cls, mesh: TriMesh) -> "SkinWalk":
        p = mesh.points[mesh.triangles]
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        g11, g12, g22 = (np.einsum("ij,ij->i", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2)))
        det = g11 * g22 - g12 * g12
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=det > 1e-300 * (g11 * g22 + 1e-300))
        dual1 = (g22[:, None] * e1 - g12[:, None] * e2) * inv[:, None]
        dual2 = (g11[:, None] * e2 - g12[:, None] * e1) * inv[:, None]
        normal, neighbour = triangle_normals(mesh), _neighbours(mesh)
        centre = p.mean(axis=1)
        rise = np.einsum("mki,mi->mk", centre[np.maximum(neighbour, 0)] - centre[:, None], normal)
        return cls(p[:, 0].copy(), dual1, dual2, normal, neighbour, (neighbour >= 0) & (rise > 0.0))

    def barycentric(self, q: np.ndarray, tri: np.ndarray) -> np.ndarray:
        """(k, 3) weights of points ``q`` (k, 3) projected onto the planes of triangles ``tri`` (k,)."""
        w = q - self.origin[tri]
        b1 = np.einsum("ij,ij->i", w, self.dual1[tri])
        b2 = np.einsum("ij,ij->i", w, self.dual2[tri])
        return np.stack([1.0 - b1 - b2, b1, b2], axis=1)

    def height(self, q: np.ndarray, tri: np.ndarray) -> np.ndarray:
        """(k,) signed heights of points ``q`` over the planes of faces ``tri``, scene units."""
        return np.einsum("ij,ij->i", q - self.origin[tri], self.face_normal[tri])

    def exit_corner(self, tri: np.ndarray, bary: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(k,) the corner opposite the edge a line leaves ``tri`` (k,) by, from the points of
        weights ``bary`` (k, 3) along ``direction`` (k, 3) projected onto the triangles' planes
        (the triangle ahead is ``neighbour[tri, corner]``); -1 on a degenerate triangle."""
        g1 = np.einsum("ij,ij->i", direction, self.dual1[tri])
        g2 = np.einsum("ij,ij->i", direction, self.dual2[tri])
        rate = np.stack([-g1 - g2, g1, g2], axis=1)         # d(weight)/d(distance) of every corner
        # The edge opposite the corner whose weight reaches 0 first is the one crossed.
        distance = np.full(rate.shape, np.inf)
        falling = rate < 0.0
        distance[falling] = np.maximum(bary[falling], 0.0) / -rate[falling]
        corner = np.argmin(distance, axis=1)
        return np.where(np.isfinite(distance[np.arange(len(tri)), corner]), corner, -1)

    def walk(self, q: np.ndarray, tri: np.ndarray, moves: int) -> tuple[np.ndarray, np.ndarray]:
        """Feet of points ``q`` (k, 3), walking at most ``moves`` edges from triangles ``tri`` (k,).

        Returns the foot triangles (k,) and the weights (k, 3) of the projections on them, clamped
        into the triangle (a walk that ran out of moves, or stopped at a border, ends on the edge).
        """
        tri = np.array(tri, dtype=np.int64)
        start = self.face_normal[tri]
        active = np.arange(len(tri))
        for _ in range(moves):
            b = self.barycentric(q[active], tri[active])
            corner = np.argmin(b, axis=1)
            ahead = self.neighbour[tri[active], corner]
            # Never round a rim sharper than a right angle in one walk: past it lies the other side
            # of a thin part (a tail, an ear), whose plane a point above this side projects onto too.
            move = (b[np.arange(len(active)), corner] < -INSIDE) & (ahead >= 0)
            move &= np.einsum("ij,ij->i", self.face_normal[np.maximum(ahead, 0)], start[active]) > 0.0
            if not move.any():
                break
            active = active[move]
            tri[active] = ahead[move]
        return tri, clamp_weights(self.barycentric(q, tri))


def clamp_weights(b: np.ndarray) -> np.ndarray:
    """(k, 3) barycentric weights moved into their triangle (negative ones to 0, renormalised)."""
    b = np.maximum(b, 0.0)
    total = b.sum(axis=1, keepdims=True)
    return np.where(total > 0.0, b / np.where(total > 0.0, total, 1.0), 1.0 / 3.0)


def _neighbours(mesh: TriMesh) -> np.ndarray:
    """(m, 3) the triangle across the edge opposite each corner, -1 on a border (or a non-manifold
    edge's third triangle)."""
    edge = mesh.tri_edges.ravel()
    order = np.argsort(edge, kind="stable")
    same = edge[order[1:]] == edge[order[:-1]]
    a, b = order[:-1][same], order[1:][same]
    across = np.full(len(edge), -1, dtype=np.int64)
    across[a], across[b] = b // 3, a // 3
    # tri_edges[t, k] runs from corner k to corner k + 1: the edge opposite corner k is slot k + 1.
    return across.reshape(-1, 3)[:, [1, 2, 0]]


_WALKS = PerObject()


def skin_walk(mesh: TriMesh) -> SkinWalk:
    """The mesh's :class:`SkinWalk`, built once per mesh."""
    return _WALKS.get(mesh, lambda: SkinWalk.of(mesh))
