"""Polygon mesh → triangle mesh with every map the later stages need.

Conventions (used by every stage after this one):

* ``triangles`` are wound right-handed: the normal ``(p1 - p0) × (p2 - p0)`` points to the front side.
  A ``leftHanded`` USD mesh is reversed here, so nothing downstream looks at ``orientation`` again.
* ``edges`` are unique, stored as ``(tail, head)`` with ``tail < head``; the edge's orientation is
  tail → head (this is the orientation of ``d0``'s rows: −1 at the tail, +1 at the head).
* ``tri_edges[t, k]`` is the edge from corner ``k`` to corner ``k + 1`` (mod 3) of triangle ``t`` and
  ``tri_edge_sign[t, k]`` is +1 where that direction is the edge's orientation, −1 where it opposes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import TopologyError
from ..ragged import ragged_arange


@dataclass(frozen=True, eq=False)
class TriMesh:
    """A triangulated mesh with its maps back to the authored polygons.

    Attributes
    ----------
    points : (n, 3) float64 array, mesh-local scene units.
    triangles : (m, 3) int64 array of point indices, right-handed.
    tri_face : (m,) int64 array, the authored face each triangle comes from.
    tri_corner : (m, 3) int64 array, the face-vertex index (into ``face_vertex_indices``, the index
        of faceVarying data) of each triangle corner.
    face_vertex_counts, face_vertex_indices : the authored topology.
    face_offsets : (F,) int64, first face-vertex index of each face.
    edges : (e, 2) int64, unique edges ``(tail, head)``, ``tail < head``.
    tri_edges, tri_edge_sign : (m, 3) arrays, see the module docstring.
    vertex_component : (n,) int64, connected component of every point (unused points get their own).
    n_components : number of components.
    left_handed : whether the authored orientation was ``leftHanded``.
    dropped_triangles : how many triangles were dropped as degenerate (a repeated point index) or as
        duplicates of another triangle.
    """

    points: np.ndarray
    triangles: np.ndarray
    tri_face: np.ndarray
    tri_corner: np.ndarray
    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    face_offsets: np.ndarray
    edges: np.ndarray
    tri_edges: np.ndarray
    tri_edge_sign: np.ndarray
    vertex_component: np.ndarray
    n_components: int
    left_handed: bool = False
    dropped_triangles: int = 0

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_faces(self) -> int:
        return len(self.face_vertex_counts)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def triangle_component(self) -> np.ndarray:
        """(m,) component of every triangle."""
        return self.vertex_component[self.triangles[:, 0]]

    @property
    def primvar_sizes(self) -> dict[str, int]:
        """Values a primvar of each interpolation holds on the authored mesh."""
        return primvar_sizes(self.n_points, self.n_faces, len(self.face_vertex_indices))

    def with_points(self, points: np.ndarray) -> "TriMesh":
        """The same topology on other point positions (a deformed frame)."""
        points = _read_only(np.array(points, dtype=np.float64))
        if points.shape != self.points.shape:
            raise TopologyError(
                f"points changed size over time ({len(points)} instead of {len(self.points)})")
        return TriMesh(**{**self.__dict__, "points": points})


def primvar_sizes(n_points: int, n_faces: int, n_face_vertices: int) -> dict[str, int]:
    """How many values a primvar of each interpolation holds on a mesh of these sizes."""
    return {"constant": 1, "uniform": n_faces, "vertex": n_points, "varying": n_points,
            "faceVarying": n_face_vertices}


def fan_triangulate(face_vertex_counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygons given only their vertex counts.

    Returns ``(tri_face, tri_corner)``: for each triangle its face and its three face-vertex indices
    ``(first, first + k, first + k + 1)``. Faces with fewer than three vertices give no triangle.
    """
    counts = np.asarray(face_vertex_counts, dtype=np.int64)
    offsets = np.cumsum(counts) - counts
    per_face = np.maximum(counts - 2, 0)
    tri_face, k = ragged_arange(per_face)
    first = offsets[tri_face]
    tri_corner = np.stack([first, first + k + 1, first + k + 2], axis=1)
    return tri_face, tri_corner


def half_edges(face_vertex_counts, face_vertex_indices) -> tuple[np.ndarray, np.ndarray]:
    """The half-edge that starts at every face-vertex (the element of faceVarying data).

    Parameters
    ----------
    face_vertex_counts : (F,) int array-like.
    face_vertex_indices : (K,) int array-like, ``K = sum(face_vertex_counts)``.

    Returns
    -------
    tail, head : (K,) int64 arrays of point indices: face-vertex ``k`` of a face runs from its corner
        to the next corner of the same face, in the face's winding order (whatever ``orientation``).
    """
    counts = np.asarray(face_vertex_counts, dtype=np.int64)
    tail = np.asarray(face_vertex_indices, dtype=np.int64)
    offsets = np.cumsum(counts) - counts
    face = np.repeat(np.arange(len(counts)), counts)
    local = np.arange(len(tail)) - offsets[face]
    head = tail[offsets[face] + (local + 1) % np.maximum(counts[face], 1)]
    return tail, head


def lookup_keys(sorted_keys: np.ndarray, positions: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``positions`` of ``keys`` in the non-empty ``sorted_keys``, −1 where a key is absent."""
    at = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return np.where(sorted_keys[at] == keys, positions[at], -1)


def edge_index(mesh: "TriMesh", a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) index into ``mesh.edges`` of the edges between points ``a`` and ``b``, −1 where none."""
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    n = mesh.n_points
    edge_keys = mesh.edges[:, 0] * n + mesh.edges[:, 1]
    return lookup_keys(edge_keys, np.arange(mesh.n_edges), np.minimum(a, b) * n + np.maximum(a, b))


def build_trimesh(points, face_vertex_counts, face_vertex_indices, *, left_handed: bool = False) -> TriMesh:
    """Triangulate a polygon mesh and build its edges, edge signs and components.

    Parameters
    ----------
    points : (n, 3) array-like, scene units.
    face_vertex_counts : (F,) int array-like.
    face_vertex_indices : (K,) int array-like, ``K = sum(face_vertex_counts)``.
    left_handed : reverse the winding of every triangle (USD ``orientation = "leftHanded"``).

    Raises
    ------
    TopologyError
        Inconsistent counts and indices, indices out of range, no usable face, or an edge shared by
        more than two triangles (non-manifold).
    """
    points = _read_only(np.array(points, dtype=np.float64).reshape(-1, 3))
    counts = np.asarray(face_vertex_counts, dtype=np.int64).ravel()
    indices = np.asarray(face_vertex_indices, dtype=np.int64).ravel()
    n = len(points)
    if counts.size and counts.min() < 0:
        raise TopologyError("faceVertexCounts has a negative count")
    if int(counts.sum()) != len(indices):
        raise TopologyError(
            f"faceVertexCounts sums to {int(counts.sum())} but faceVertexIndices has {len(indices)} entries")
    if indices.size and (indices.min() < 0 or indices.max() >= n):
        raise TopologyError(f"faceVertexIndices refers to points outside 0..{n - 1}")

    tri_face, tri_corner = fan_triangulate(counts)
    if left_handed:
        tri_corner = tri_corner[:, [0, 2, 1]]
    triangles = indices[tri_corner]

    # Topologically degenerate (a point used twice) and duplicated triangles carry no area of their own.
    repeated = ((triangles[:, 0] == triangles[:, 1]) | (triangles[:, 1] == triangles[:, 2])
                | (triangles[:, 2] == triangles[:, 0]))
    keep = ~repeated
    if keep.any():
        corners = np.sort(triangles[keep], axis=1)
        # One int64 key per triangle (a row-wise unique sorts slowly): number the (a, b) pairs, then
        # key on (pair, c), which fits in int64 for any mesh that fits in memory.
        _, pair = np.unique(corners[:, 0] * n + corners[:, 1], return_inverse=True)
        _, first = np.unique(pair.ravel() * n + corners[:, 2], return_index=True)
        unique_mask = np.zeros(int(keep.sum()), dtype=bool)
        unique_mask[first] = True
        keep[np.flatnonzero(keep)] = unique_mask
    dropped = int(len(triangles) - keep.sum())
    tri_face, tri_corner, triangles = tri_face[keep], tri_corner[keep], triangles[keep]
    if len(triangles) == 0:
        raise TopologyError("the mesh has no face with three or more distinct points")

    half_tail = triangles.ravel()
    half_head = triangles[:, [1, 2, 0]].ravel()
    low, high = np.minimum(half_tail, half_head), np.maximum(half_tail, half_head)
    key = low * n + high
    unique_keys, edge_of_half, uses = np.unique(key, return_inverse=True, return_counts=True)
    edges = np.stack([unique_keys // n, unique_keys % n], axis=1)
    if uses.max() > 2:
        bad = edges[np.argmax(uses)]
        raise TopologyError(
            f"non-manifold edge between points {bad[0]} and {bad[1]} "
            f"({uses.max()} faces share it; split the mesh there)")
    tri_edges = edge_of_half.reshape(-1, 3)
    tri_edge_sign = np.where(half_tail < half_head, 1, -1).reshape(-1, 3).astype(np.int8)

    n_components, vertex_component = connected_components(n, edges[:, 0], edges[:, 1])

    return TriMesh(
        points=points, triangles=triangles, tri_face=tri_face, tri_corner=tri_corner,
        face_vertex_counts=counts, face_vertex_indices=indices,
        face_offsets=np.cumsum(counts) - counts, edges=edges, tri_edges=tri_edges,
        tri_edge_sign=tri_edge_sign, vertex_component=vertex_component.astype(np.int64),
        n_components=int(n_components), left_handed=bool(left_handed), dropped_triangles=dropped)


def _read_only(array: np.ndarray) -> np.ndarray:
    """The mesh owns its points and nobody writes them: geometry caches what it derives from them."""
    array.flags.writeable = False
    return array


def connected_components(n: int, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the graph on ``n`` nodes with the edges ``(a[i], b[i])``.

    Returns ``(count, labels)``: labels (n,) int64 number the components in the order of their lowest
    node (an isolated node is a component of its own), as ``scipy.sparse.csgraph`` does.

    Parallel union–find in numpy: every root hooks onto the lowest root it shares an edge with and
    paths are then halved until every node points at its root; edges inside one tree drop out.
    A mesh needs a handful of rounds. It serves every mesh size (the triangulation and the field's
    split both call it), so reading a mesh needs no scipy.
    """
    parent = np.arange(n, dtype=np.int64)
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    while len(a):
        root_a, root_b = parent[a], parent[b]
        apart = root_a != root_b
        a, b, root_a, root_b = a[apart], b[apart], root_a[apart], root_b[apart]
        if not len(a):
            break
        # Roots only hook onto lower roots, so no cycle can form.
        np.minimum.at(parent, np.maximum(root_a, root_b), np.minimum(root_a, root_b))
        while True:
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
    roots, labels = np.unique(parent, return_inverse=True)
    return len(roots), labels.astype(np.int64)


def closed_components(mesh: TriMesh) -> np.ndarray:
    """(n_components,) bool: the component has triangles and no boundary edge."""
    uses = np.bincount(mesh.tri_edges.ravel(), minlength=mesh.n_edges)
    component = mesh.vertex_component[mesh.edges[:, 0]]
    open_ = np.bincount(component[uses == 1], minlength=mesh.n_components) > 0
    has_triangles = np.bincount(mesh.triangle_component, minlength=mesh.n_components) > 0
    return has_triangles & ~open_
