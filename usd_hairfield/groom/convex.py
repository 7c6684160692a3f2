"""Where the skin is a convex body on its own, hair kept over a face's plane is outside all skin.

The last pass of long hair (:mod:`.clearance`) asks every point of a long hair for its nearest face:
that is how it finds skin other than the skin the hair's walk keeps it over. On a skin with no such
other skin near the hair the pass has nothing to do, and on a fine mesh, where every coat is long,
it costs minutes. This module tells, once per mesh and cheaply, which triangles lie on such skin,
and, per hair, which of their hairs need no pass. The argument (SPEC §9's guarantees, exactly):

1. **Convex at every vertex.** A triangle qualifies when its connected component is closed (no
   border edge), consistently oriented, and every neighbour of every corner of every face of it
   lies on or below that face's plane (behind its front side). Then the solid the component bounds
   is convex near every vertex: the planes of the faces around a vertex bound a convex cone that
   holds the whole star, which covers a neighbourhood of the vertex in the cone's boundary. Along
   an edge (its two faces and the far corners of both are among those neighbours) and inside a
   face it is convex anyway.
2. **Convex.** A closed connected set that is convex near each of its points is convex
   (Tietze–Nakajima): the component bounds a convex solid ``K``, and the plane of every one of its
   faces supports ``K`` — ``K`` lies on or below it.
3. **Outside.** A point ``q`` at height ``h > 0`` over the plane of any face of the component lies
   outside ``K``, at least ``h`` from it (every point of ``K`` is on or below that plane). So a hair
   point at least its radius over the plane of its root's face, or of the face its walk's foot is
   on, is outside this skin with the clearance SPEC §9 asks for, wherever along the skin it is.
4. **No other skin.** The component's bounding box, widened by twice the coat's reach (a hair's
   points lie within its length of its root, a few percent over the reach at most), meets no other
   component's box: no face of other skin is anywhere near such a hair.

A hair from a qualifying triangle all of whose points but the root pass (3) is therefore outside
all skin, and the pass — which only ever moves points inside the skin or closer to it than their
clearance — is left out for it. On a sphere every hair is; on a body with folds (the mouse) no
triangle qualifies and every long hair goes through the pass as before. The test is exact on the
mesh's points: on coplanar faces, whose corners' heights round either way, it may fail (the pass
then runs), never pass wrongly by more than the rounding of the points (far below any hair's
radius).
"""

from __future__ import annotations

import numpy as np

from ..memo import PerObject
from ..mesh.topology import TriMesh, closed_components
from .skin import skin_walk

#: (face, neighbour) pairs of points' stars looked at at once (bounds the memory of the test).
PAIRS_PER_BLOCK = 1 << 22
#: A point passes (3) at this fraction of its clearance: the pass's own tolerance (it lifts a point
#: closer than ``clearance · (1 − 1e-6)``), so no point the pass would leave is sent to it.
TOLERANCE = 1e-6


def convex_components(mesh: TriMesh) -> np.ndarray:
    """(n_components,) bool: the component is closed, consistently oriented, and every neighbour of
    each corner of each of its faces lies on or below that face's plane (steps 1 and 2 of the
    module docstring)."""
    good = closed_components(mesh) & _oriented(mesh)
    # Every point's neighbours (from the edges both ways) and faces, by point; on a closed surface
    # a point has as many of each: its star, looked at for all the points of one degree at once.
    tail = np.concatenate([mesh.edges[:, 0], mesh.edges[:, 1]])
    head = np.concatenate([mesh.edges[:, 1], mesh.edges[:, 0]])[np.argsort(tail, kind="stable")]
    degree = np.bincount(tail, minlength=mesh.n_points)
    corner = mesh.triangles.ravel()
    star = np.argsort(corner, kind="stable") // 3
    faces = np.bincount(corner, minlength=mesh.n_points)
    normal = skin_walk(mesh).face_normal
    closed = good[mesh.vertex_component] & (faces == degree) & (degree > 0)
    first_link, first_face = np.cumsum(degree) - degree, np.cumsum(faces) - faces
    for d in np.unique(degree[closed]):
        points = np.flatnonzero(closed & (degree == d))
        for rows in np.array_split(points, -(-len(points) * d * d // PAIRS_PER_BLOCK)):
            link = head[first_link[rows, None] + np.arange(d)]          # (k, d)
            around = star[first_face[rows, None] + np.arange(d)]          # (k, d)
            n = normal[around]
            height = (np.einsum("kfi,kli->kfl", n, mesh.points[link])
                      - np.einsum("kfi,ki->kf", n, mesh.points[rows])[:, :, None])
            # A face's own corners lie in its plane (their heights are its rounding).
            own = (mesh.triangles[around][:, :, None, :] == link[:, None, :, None]).any(axis=3)
            above = ((height > 0.0) & ~own).any(axis=(1, 2))
            good[mesh.vertex_component[rows[above]]] = False
    return good


def _oriented(mesh: TriMesh) -> np.ndarray:
    """(n_components,) bool: every edge of the component used twice is run both ways (its two
    faces agree on the front side)."""
    sign = np.zeros(mesh.n_edges, dtype=np.int64)
    np.add.at(sign, mesh.tri_edges.ravel(), mesh.tri_edge_sign.ravel().astype(np.int64))
    uses = np.bincount(mesh.tri_edges.ravel(), minlength=mesh.n_edges)
    bad = (uses == 2) & (sign != 0)
    return np.bincount(mesh.vertex_component[mesh.edges[bad, 0]], minlength=mesh.n_components) == 0


def _alone(mesh: TriMesh, margin: float, rows: np.ndarray) -> np.ndarray:
    """(len(rows),) bool: each of components ``rows``' bounding box widened by ``margin`` (scene
    units) meets no other component's box (step 4); rows a block at a time against every box, so
    the memory stays bounded however many pieces the mesh has."""
    n = mesh.n_components
    low = np.full((n, 3), np.inf)
    high = np.full((n, 3), -np.inf)
    used = np.unique(mesh.triangles)
    np.minimum.at(low, mesh.vertex_component[used], mesh.points[used])
    np.maximum.at(high, mesh.vertex_component[used], mesh.points[used])
    alone = np.zeros(len(rows), dtype=bool)
    step = max(1, BOXES_PER_BLOCK // max(n, 1))
    for at in range(0, len(rows), step):
        r = rows[at:at + step]
        meets = ((low[r, None] - margin <= high[None]) & (low[None] <= high[r, None] + margin)).all(axis=2)
        alone[at:at + step] = meets.sum(axis=1) <= 1     # itself (a component without faces: none)
    return alone


#: (component, component) box pairs compared at once (bounds the memory on a mesh of many pieces).
BOXES_PER_BLOCK = 1 << 22


_CONVEX = PerObject()


def convex_triangles(mesh: TriMesh, reach: float) -> np.ndarray:
    """(m,) bool: the triangles on a convex component alone within twice ``reach`` (scene units, the
    coat's longest hair) of its box, built once per mesh and reach (steps 1, 2 and 4)."""
    def build() -> np.ndarray:
        good = convex_components(mesh)
        rows = np.flatnonzero(good)
        good[rows] = _alone(mesh, 2.0 * float(reach), rows)
        return good[mesh.triangle_component]

    return _CONVEX.get(mesh, build, float(reach))


def outside(mesh: TriMesh, face: np.ndarray, points: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """(k,) bool: the hairs ``points`` (k, n, 3), the root first, all of whose other points lie at
    least ``clearance`` (k,) scene units over the plane of ``face`` (k,) or (k, n) (for each point a
    face of its root's component: the root's, or its walk's foot); on a :func:`convex_triangles`
    root those are outside all skin (step 3 of the module docstring)."""
    walk = skin_walk(mesh)
    face = np.broadcast_to(face[:, None] if face.ndim == 1 else face, points.shape[:2])[:, 1:]
    height = np.einsum("ijk,ijk->ij", points[:, 1:] - walk.origin[face], walk.face_normal[face])
    return (height >= (1.0 - TOLERANCE) * clearance[:, None]).all(axis=1)
