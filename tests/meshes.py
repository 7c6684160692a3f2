"""Small procedural test meshes (plain numpy), shared by every stage's tests.

Each function returns a :class:`~usd_hairfield.mesh.topology.TriMesh` built through ``build_trimesh``
so the meshes go through the same triangulation and edge bookkeeping as authored USD meshes.
"""

from __future__ import annotations

import numpy as np

from usd_hairfield.mesh.topology import TriMesh, build_trimesh


def single_triangle(points=((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))) -> TriMesh:
    """One triangle with the given three corners (default: the right isosceles unit triangle)."""
    return build_trimesh(np.asarray(points, dtype=np.float64), [3], [0, 1, 2])


def grid_plane(nx: int = 8, ny: int = 8, size: float = 1.0) -> TriMesh:
    """A square ``size × size`` plane in z = 0 of ``nx × ny`` quads, fan-triangulated.

    Every quad splits along the same diagonal, whose cotangent weight is exactly zero: the hard case
    for anything that divides by ⋆1.
    """
    xs, ys = np.meshgrid(np.linspace(0.0, size, nx + 1), np.linspace(0.0, size, ny + 1), indexing="xy")
    points = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    v0 = (j * (nx + 1) + i).ravel()
    quads = np.stack([v0, v0 + 1, v0 + nx + 2, v0 + nx + 1], axis=1)
    return build_trimesh(points, np.full(len(quads), 4), quads.ravel())


_PHI = (1.0 + 5.0 ** 0.5) / 2.0
_ICOSAHEDRON_POINTS = np.array(
    [[-1, _PHI, 0], [1, _PHI, 0], [-1, -_PHI, 0], [1, -_PHI, 0],
     [0, -1, _PHI], [0, 1, _PHI], [0, -1, -_PHI], [0, 1, -_PHI],
     [_PHI, 0, -1], [_PHI, 0, 1], [-_PHI, 0, -1], [-_PHI, 0, 1]], dtype=np.float64)
_ICOSAHEDRON_FACES = np.array(
    [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
     [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
     [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)


def icosphere_arrays(level: int = 2, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(n, 3)`` and outward-wound triangles ``(20·4^level, 3)`` of a subdivided icosahedron."""
    points = _ICOSAHEDRON_POINTS / np.linalg.norm(_ICOSAHEDRON_POINTS[0])
    faces = _ICOSAHEDRON_FACES
    for _ in range(level):
        n = len(points)
        half = np.stack([faces, faces[:, [1, 2, 0]]], axis=2).reshape(-1, 2)
        key = half.min(axis=1) * n + half.max(axis=1)
        unique_keys, midpoint_of_half = np.unique(key, return_inverse=True)
        mid = points[unique_keys // n] + points[unique_keys % n]
        points = np.concatenate([points, mid / np.linalg.norm(mid, axis=1, keepdims=True)])
        m01, m12, m20 = (n + midpoint_of_half.reshape(-1, 3)).T
        a, b, c = faces.T
        faces = np.concatenate([np.stack(t, axis=1) for t in
                                ((a, m01, m20), (m01, b, m12), (m20, m12, c), (m01, m12, m20))])
    return points * radius, faces


def icosphere(level: int = 2, radius: float = 1.0) -> TriMesh:
    """A subdivided icosahedron on a sphere of ``radius`` about the origin (42 points at level 1)."""
    points, faces = icosphere_arrays(level, radius)
    return build_trimesh(points, np.full(len(faces), 3), faces.ravel())


def uv_sphere(n_lon: int = 16, n_lat: int = 8, radius: float = 1.0) -> TriMesh:
    """A latitude–longitude sphere: quads between parallels, triangle fans at the poles (z axis).

    Both poles are single points, so the mesh is closed and quad-dominant like a modelled sphere.
    """
    theta = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]            # polar angle of the inner rings
    phi = np.linspace(0.0, 2.0 * np.pi, n_lon, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    points = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]]) * radius
    north, south = 0, len(points) - 1
    k = np.arange(n_lon)
    k1 = (k + 1) % n_lon
    top = np.stack([np.full(n_lon, north), 1 + k, 1 + k1], axis=1)
    bottom = np.stack([np.full(n_lon, south), 1 + (n_lat - 2) * n_lon + k1,
                       1 + (n_lat - 2) * n_lon + k], axis=1)
    r = np.arange(n_lat - 2)[:, None]
    a, b = 1 + r * n_lon + k, 1 + r * n_lon + k1
    quads = np.stack([a, a + n_lon, b + n_lon, b], axis=-1).reshape(-1, 4)
    counts = np.concatenate([np.full(n_lon, 3), np.full(len(quads), 4), np.full(n_lon, 3)])
    indices = np.concatenate([top.ravel(), quads.ravel(), bottom.ravel()])
    return build_trimesh(points, counts, indices)


def torus(n_major: int = 24, n_minor: int = 12, major: float = 1.0, minor: float = 0.35) -> TriMesh:
    """A genus-1 torus about the z axis, quads split into outward-wound triangles."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n_major, endpoint=False),
                       np.linspace(0, 2 * np.pi, n_minor, endpoint=False), indexing="ij")
    radial = major + minor * np.cos(v)
    points = np.stack([radial * np.cos(u), radial * np.sin(u), minor * np.sin(v)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    a = i * n_minor + j
    b = ((i + 1) % n_major) * n_minor + j
    c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    d = i * n_minor + (j + 1) % n_minor
    quads = np.stack([a, b, c, d], axis=-1).reshape(-1, 4)
    return build_trimesh(points, np.full(len(quads), 4), quads.ravel())


def merged(*meshes: TriMesh) -> TriMesh:
    """Several meshes as one mesh with several connected components (triangles only)."""
    offsets = np.cumsum([0] + [m.n_points for m in meshes[:-1]])
    points = np.concatenate([m.points for m in meshes])
    triangles = np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)])
    return build_trimesh(points, np.full(len(triangles), 3), triangles.ravel())


def equator_edges(points: np.ndarray, edges: np.ndarray, up: int) -> tuple[np.ndarray, np.ndarray]:
    """``(on, eastwards)``, (e,) bools: the edges within 0.6 mean edge lengths of the equator of axis
    ``up`` that run east–west, and whether each runs tail → head eastwards about that axis."""
    p = points[edges]
    tangent = p[:, 1] - p[:, 0]
    length = np.linalg.norm(tangent, axis=1)
    east = np.cross(np.eye(3)[up], p.mean(axis=1))
    along = np.einsum("ij,ij->i", tangent / length[:, None], east / np.linalg.norm(east, axis=1)[:, None])
    on = (np.abs(p[:, :, up]).max(axis=1) < 0.6 * length.mean()) & (np.abs(along) > 0.7)
    return on, along > 0


def two_shells(level: int = 5, gap: float = 0.003, apart: bool = False) -> TriMesh:
    """An icosphere and a copy ``1 + gap`` times its size about the same centre (an eyeball in its
    socket, a garment's lining), wound oppositely; ``apart`` moves the copy 3 radii away instead."""
    points, faces = icosphere_arrays(level)
    outer = points * (1.0 + gap) + ([3.0, 0.0, 0.0] if apart else 0.0)
    triangles = np.concatenate([faces, faces[:, ::-1] + len(points)])
    return build_trimesh(np.concatenate([points, outer]), np.full(len(triangles), 3), triangles.ravel())


def folded_sheet(n: int = 64, gap: float = 0.003, folded: bool = True) -> TriMesh:
    """A 2 × 1 grid plane of ``2n × n`` quads folded in half over x = 1, its halves ``gap`` apart
    (``folded=False``: the same sheet flat)."""
    sheet = grid_plane(2 * n, n, 2.0)
    points = sheet.points * [1.0, 0.5, 1.0]
    if folded:
        back = points[:, 0] > 1.0
        points[back, 0] = 2.0 - points[back, 0]
        points[back, 2] = gap
    return build_trimesh(points, np.full(len(sheet.triangles), 3), sheet.triangles.ravel())


def thin_plate(n: int = 64, thickness: float = 0.003) -> TriMesh:
    """A closed unit-square plate ``thickness`` thick: two ``n × n`` grids (top facing +z, bottom
    facing −z) joined along their border by one row of quads."""
    top = grid_plane(n, n)
    k = np.arange(n)
    ring = np.concatenate([k, n + k * (n + 1), (n + 1) * n + n - k, (n - k) * (n + 1)])   # counter-clockwise
    count = top.n_points
    rim = np.stack([ring, ring + count, np.roll(ring, -1) + count, np.roll(ring, -1)], axis=1)
    points = np.concatenate([top.points + [0.0, 0.0, thickness / 2], top.points - [0.0, 0.0, thickness / 2]])
    triangles = np.concatenate([top.triangles, top.triangles[:, ::-1] + count])
    counts = np.concatenate([np.full(len(triangles), 3), np.full(len(rim), 4)])
    return build_trimesh(points, counts, np.concatenate([triangles.ravel(), rim.ravel()]))
