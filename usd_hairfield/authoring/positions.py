"""Positions instead of indices (SPEC §12): the vertex, face or edge path nearest to where a groomer points.

Every position is in the mesh's local space, at its rest pose (the pose the pipeline grooms).
"""

from __future__ import annotations

import numpy as np
from pxr import Usd

from ..errors import InputError
from ..mesh.closest import nearest_on_mesh, nearest_points
from ..mesh.geometry import resample_polyline
from .prims import topology, where

#: A polyline is followed through samples this far apart, relative to the mesh's median edge length.
PATH_SAMPLING = 0.25


def _positions(xyz, at: str | None) -> tuple[np.ndarray, bool]:
    """``((k, 3) float64, whether one point was given)``; finite coordinates only."""
    try:
        positions = np.asarray(xyz, dtype=np.float64)
    except (TypeError, ValueError):
        positions = np.zeros((0, 2))
    single = positions.shape == (3,)
    positions = positions.reshape(-1, 3) if positions.ndim in (1, 2) and positions.shape[-1:] == (3,) else None
    if positions is None or not np.isfinite(positions).all():
        raise InputError(f"positions must be finite (x, y, z) points, not {xyz!r}", prim=at)
    return positions, single


def nearest_vertex(mesh_prim: Usd.Prim, xyz):
    """The index of the mesh point nearest to ``xyz`` (mesh-local): an int for one point, an (k,)
    int array for (k, 3) points."""
    mesh = topology(mesh_prim)
    positions, single = _positions(xyz, where(mesh_prim))
    index = nearest_points(mesh.points, positions)
    return int(index[0]) if single else index


def nearest_face(mesh_prim: Usd.Prim, xyz):
    """The index of the authored face whose closest point is nearest to ``xyz`` (mesh-local): an int
    for one point, an (k,) int array for (k, 3) points."""
    mesh = topology(mesh_prim)
    positions, single = _positions(xyz, where(mesh_prim))
    face = mesh.tri_face[nearest_on_mesh(mesh, positions)[0]]
    return int(face[0]) if single else face


def edge_path(mesh_prim: Usd.Prim, polyline) -> list[tuple[int, int]]:
    """The directed vertex pairs ``[(a, b), ...]`` of a connected edge path following ``polyline``.

    The polyline (mesh-local, first point to last; it may float above the skin) is sampled every
    quarter of the median edge length; each sample goes to its nearest point, consecutive points
    that share no edge are joined by the shortest edge path between them, and loops are cut, so no
    edge appears twice. Ready for ``set_edge_constraints([(pair, 1.0) for pair in path])``.

    Raises
    ------
    InputError
        Fewer than two points, non-finite ones, or a polyline that stays at one mesh point.
    """
    at = where(mesh_prim)
    mesh = topology(mesh_prim)
    points, _ = _positions(polyline, at)
    if len(points) < 2:
        raise InputError("an edge path needs a polyline of at least two points", prim=at)
    edge_length = np.linalg.norm(np.diff(mesh.points[mesh.edges], axis=1)[:, 0], axis=1)
    spacing = PATH_SAMPLING * float(np.median(edge_length))
    vertices = nearest_points(mesh.points, resample_polyline(points, spacing))
    vertices = vertices[np.r_[True, vertices[1:] != vertices[:-1]]]
    if len(vertices) < 2:
        raise InputError("the polyline stays near one mesh point: no edge follows it", prim=at)
    return _pairs(_loop_erased(_joined(mesh, vertices, edge_length, at)))


def _joined(mesh, vertices: np.ndarray, edge_length: np.ndarray, at: str | None) -> np.ndarray:
    """The vertex sequence with every step that is not an edge replaced by a shortest edge path."""
    keys = mesh.edges[:, 0] * mesh.n_points + mesh.edges[:, 1]
    low, high = np.minimum(vertices[:-1], vertices[1:]), np.maximum(vertices[:-1], vertices[1:])
    step_keys = low * mesh.n_points + high
    is_edge = np.isin(step_keys, keys)
    if is_edge.all():
        return vertices
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    n = mesh.n_points
    graph = coo_matrix((np.maximum(edge_length, 1e-300), (mesh.edges[:, 0], mesh.edges[:, 1])), shape=(n, n))
    gaps = np.flatnonzero(~is_edge)
    _, previous = dijkstra(graph.tocsr(), directed=False, indices=vertices[gaps + 1], return_predecessors=True)
    pieces, start = [], 0
    for row, gap in enumerate(gaps):   # one shortest path per gap between samples
        pieces.append(vertices[start:gap + 1])
        step, target = [], vertices[gap]
        while target >= 0 and target != vertices[gap + 1]:
            target = previous[row, target]
            step.append(target)
        if not step or step[-1] < 0:
            raise InputError("the polyline crosses between pieces of the mesh that no edge joins", prim=at)
        pieces.append(np.asarray(step[:-1], dtype=np.int64))
        start = gap + 1
    pieces.append(vertices[start:])
    return np.concatenate(pieces)


def _loop_erased(vertices: np.ndarray) -> list[int]:
    """The path with every loop cut out (where it comes back to a point, it resumes from there)."""
    path: list[int] = []
    position: dict[int, int] = {}
    for vertex in vertices.tolist():
        if vertex in position:
            for dropped in path[position[vertex] + 1:]:
                del position[dropped]
            del path[position[vertex] + 1:]
        else:
            position[vertex] = len(path)
            path.append(vertex)
    return path


def _pairs(path: list[int]) -> list[tuple[int, int]]:
    return [(int(a), int(b)) for a, b in zip(path[:-1], path[1:])]
