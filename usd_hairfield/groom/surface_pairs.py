"""Conflicting root candidates found on the skin's triangles instead of in space (numpy only).

Two candidates on one triangle are compared on that triangle's own plane: its isometric 2D
coordinates follow from the barycentric ones, and the triangle is cut into strips as high as the
largest conflict radius of its candidates, so that every pair closer than that lies in one strip or
in two neighbouring ones. The strips of all triangles are numbered one after the other and the
candidates sorted by strip, then along it: a candidate's rivals are the next few in that order, and
those from a radius behind it in the next strip, found with one binary search.

Candidates on two different triangles can only be that close near the triangles' edges, where the
skin bends by less than a right angle (then the point of the other triangle, seen from the first
one's plane, lies beyond its boundary): the points within the conflict radius of the neighbourhood
of their triangle's edges, and every point of a triangle at a sharp crease (a corner whose faces'
normals stray more than 45° from their mean), are the **band**, which the caller searches in space
(:func:`.pairs.close_pairs`). The band is a small share of the points when triangles hold many
roots (about 2/√k of them for k roots a triangle: a fifth of the mouse's candidates at 133 roots
a triangle), and every point on meshes finer than the spacing of the roots, where the search is the
spatial one it replaces. Skin that touches itself away from any crease (two sheets pressed
together) is the one case the spatial search saw and this does not: each sheet keeps its density.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..memo import PerObject
from ..mesh.topology import TriMesh
from ..ragged import ragged_arange


@dataclass(frozen=True, eq=False)
class TrianglePlanes:
    """Every triangle in its own plane: corner A at the origin, B on the u axis, C above it.

    ``length`` (m,) is |AB|; ``c_u``, ``c_v`` (m,) are C's coordinates (``c_v`` ≥ 0); ``height``
    (m, 3) is the distance from each corner to the line of the opposite edge, so a point of
    barycentric coordinates ``b`` lies ``b[i] × height[i]`` from the edge opposite corner ``i``;
    ``inradius`` (m,) is the farthest a point can be from the edges. ``normal`` (m, 3) are unit
    normals; the triangles around each point are ``fan_triangle[fan_start[p]:][:fan_count[p]]``.
    """

    length: np.ndarray
    c_u: np.ndarray
    c_v: np.ndarray
    height: np.ndarray
    inradius: np.ndarray
    normal: np.ndarray
    fan_triangle: np.ndarray
    fan_start: np.ndarray
    fan_count: np.ndarray

    @classmethod
    def of(cls, mesh: TriMesh) -> "TrianglePlanes":
        """The mesh's planes, built once per mesh."""
        return _PLANES.get(mesh, lambda: cls._build(mesh))

    @classmethod
    def _build(cls, mesh: TriMesh) -> "TrianglePlanes":
        corners = mesh.points[mesh.triangles].astype(np.float64)
        ab, ac, bc = (corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0],
                      corners[:, 2] - corners[:, 1])
        length = np.sqrt(np.einsum("ij,ij->i", ab, ab))
        c_u = np.einsum("ij,ij->i", ac, ab) / np.maximum(length, 1e-300)
        c_v = np.sqrt(np.maximum(np.einsum("ij,ij->i", ac, ac) - c_u * c_u, 0.0))
        opposite = np.sqrt(np.stack([np.einsum("ij,ij->i", e, e) for e in (bc, ac, ab)], axis=1))
        height = (length * c_v)[:, None] / np.maximum(opposite, 1e-300)
        inradius = length * c_v / np.maximum(opposite.sum(axis=1), 1e-300)
        normal = np.cross(ab, ac)
        normal /= np.maximum(np.sqrt(np.einsum("ij,ij->i", normal, normal)), 1e-300)[:, None]
        corner_point = mesh.triangles.ravel()
        fan_count = np.bincount(corner_point, minlength=len(mesh.points))
        fan_triangle = np.argsort(corner_point, kind="stable") // 3
        return cls(length, c_u, c_v, height, inradius, normal, fan_triangle,
                   np.cumsum(fan_count) - fan_count, fan_count)


_PLANES = PerObject()


def largest_radius(planes: TrianglePlanes, tri: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(m,) the largest conflict ``radius`` of the candidates on each triangle (0 for none), given
    their triangles ``tri`` (c,)."""
    largest = np.zeros(len(planes.length))
    np.maximum.at(largest, tri, radius)
    return largest


def pairs_within_triangles(planes: TrianglePlanes, tri: np.ndarray, bary: np.ndarray,
                           radius: np.ndarray, largest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)`` of candidates on the same triangle closer than the mean of their
    radii, each pair once (measured on the triangle's plane).

    ``tri`` (c,), ``bary`` (c, 3) and ``radius`` (c,) are the candidates' triangles, barycentric
    coordinates and conflict radii (scene units); ``largest`` their :func:`largest_radius`.
    """
    if len(tri) < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    # Each triangle is cut into strips as high as its largest radius, numbered one triangle after
    # the other; the candidates are sorted by strip, then along it.
    used = largest > 0.0
    strips = np.where(used, np.floor(planes.c_v / np.where(used, largest, 1.0)).astype(np.int64) + 1, 0)
    first_strip = np.cumsum(strips) - strips
    low_u = np.minimum(0.0, planes.c_u)
    span = np.maximum(planes.length, planes.c_u) - low_u
    u = bary[:, 1] * np.take(planes.length, tri) + bary[:, 2] * np.take(planes.c_u, tri) - np.take(low_u, tri)
    v = bary[:, 2] * np.take(planes.c_v, tri)
    strip = np.take(first_strip, tri) + np.minimum((v / np.take(largest, tri)).astype(np.int64),
                                                   np.take(strips - 1, tri))
    # Along a strip the key rises from its number by at most a half: strip first, then u.
    key = strip + 0.5 * u / np.maximum(np.take(span, tri), 1e-300)
    order = np.argsort(key)
    # In that order: the candidates' own values gathered, their triangles' looked up (small tables).
    key, strip, u, v, tri = (np.take(a, order) for a in (key, strip, u, v, tri))
    reach = np.take(largest, tri)
    n = len(key)
    parts_i, parts_j = [], []
    # The same strip: the following candidates while they are less than a radius further along (the
    # first step on whole slices).
    i = np.flatnonzero((strip[1:] == strip[:-1]) & (u[1:] - u[:-1] < reach[:-1]))
    parts_i.append(i)
    parts_j.append(i + 1)
    ahead = 2
    i = i[i + ahead < n]
    while len(i):
        j = i + ahead
        near = (strip[j] == strip[i]) & (u[j] - u[i] < reach[i])
        i = i[near]
        parts_i.append(i)
        parts_j.append(j[near])
        ahead += 1
        i = i[i + ahead < n]
    # The next strip of the same triangle: from the first candidate a radius behind, while less
    # than a radius ahead. One more entry past the end, in no strip, ends every walk that gets there.
    i = np.flatnonzero(strip < np.take(first_strip + strips - 1, tri))
    above, limit = strip[i] + 1, u[i] + reach[i]
    j = np.searchsorted(key, above + 0.5 * np.maximum(u[i] - reach[i], 0.0)
                        / np.maximum(np.take(span, tri[i]), 1e-300))
    strip_past, u_past = np.append(strip, -1), np.append(u, np.inf)
    while len(i):
        near = (np.take(strip_past, j) == above) & (np.take(u_past, j) < limit)
        i, j, above, limit = i[near], j[near], above[near], limit[near]
        parts_i.append(i)
        parts_j.append(j)
        j = j + 1
    i, j = np.concatenate(parts_i), np.concatenate(parts_j)
    du, dv = u[i] - u[j], v[i] - v[j]
    i, j = order[i], order[j]
    close = du * du + dv * dv < (0.5 * (radius[i] + radius[j])) ** 2
    return i[close], j[close]


def near_edges(mesh: TriMesh, planes: TrianglePlanes, tri: np.ndarray, bary: np.ndarray,
               largest: np.ndarray) -> np.ndarray:
    """(c,) bool: the candidates that may conflict with one on another triangle (the band).

    Those closer to their triangle's boundary than the largest radius of the candidates on the
    triangles that share a corner with it (``largest``: :func:`largest_radius`; a conflict across
    an edge is shorter than the larger radius of the two; beyond one ring of triangles the radii
    are assumed to vary no faster).
    """
    corner = np.zeros(len(mesh.points))
    np.maximum.at(corner, mesh.triangles.ravel(), np.repeat(largest, 3))
    reach = corner[mesh.triangles].max(axis=1)
    height = planes.height[tri]
    # Column by column: a reduction along the short axis of an (c, 3) array is several times slower.
    distance = np.minimum(np.minimum(bary[:, 0] * height[:, 0], bary[:, 1] * height[:, 1]),
                          bary[:, 2] * height[:, 2])
    band = distance < reach[tri]
    # Triangles with points farther from their edges than that, at a corner where the skin folds
    # by more than a right angle: all their points.
    deep = np.flatnonzero((planes.inradius > reach) & (largest > 0.0))
    if len(deep):
        corners = np.unique(mesh.triangles[deep])
        folded = np.zeros(len(mesh.points), dtype=bool)
        folded[corners[_folds(planes, corners)]] = True
        band |= folded[mesh.triangles].any(axis=1)[tri]
    return band


def _folds(planes: TrianglePlanes, points: np.ndarray) -> np.ndarray:
    """(k,) bool: the ``points`` two of whose triangles' normals are more than a right angle apart."""
    count, start = planes.fan_count[points], planes.fan_start[points]
    row, k = ragged_arange(count * count)
    a = planes.fan_triangle[start[row] + k // count[row]]
    b = planes.fan_triangle[start[row] + k % count[row]]
    folded = np.zeros(len(points), dtype=bool)
    folded[row[np.einsum("ij,ij->i", planes.normal[a], planes.normal[b]) < 0.0]] = True
    return folded
