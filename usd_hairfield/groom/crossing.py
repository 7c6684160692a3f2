"""Which straight hairs cross the skin, decided exactly on their drawn points (SPEC §9).

A hair drawn in its root's frame (:mod:`.shapes`) is a polyline from a root on triangle ``t``. It
enters a closed skin, or passes through an open one, only through a face: testing every segment
against every face would settle it, and three facts leave few (hair, face) pairs to test:

* **Its root's plane.** A hair whose points (but the root) all lie above the plane of ``t`` lies in
  that open half-space: it meets no face whose corners, those it shares with ``t`` aside, lie on or
  below the plane (within :data:`FLAT`, on both counts). Per triangle, the faces within the coat's
  reach (bounding spheres) with a corner above its plane are listed once per coat
  (:class:`RisingFaces`: 52 of the mouse's 1,688 a triangle, none on a convex skin). A hair with
  a point on or below its root's plane is reported as it is (:func:`crossing_hairs`' ``dips``); on
  the mouse none is.
* **Boxes.** A segment that meets a face lies in the box of its hair's points, which then overlaps
  the face's box and straddles the face's plane. A triangle's hairs are tested by their joint box
  first, then in runs of :data:`RUN`, then hair by hair. These tests run in float32 (the points'
  precision) and only ever pass more than exact ones would: the faces' boxes are rounded outwards,
  and the plane's test is widened by 2^-17 of the largest coordinate (its float32 rounding, a few
  units in 2^24 of it, with room to spare).
* **The segments.** What is left is decided on the hair's own points: a segment meets the face where
  its ends' heights over the face's plane differ in sign (or touch it) and the point between them
  where the height is 0 lies in the face, both within :data:`MARGIN` (the points are float32).

The hairs that cross are turned up in their own plane just enough to clear every face
(:func:`turn_until_clear`); a hair that a right angle of turn does not clear is left to the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..memo import PerObject
from ..mesh.geometry import row_norms
from ..mesh.topology import TriMesh
from ..ragged import ragged_arange
from .convex import convex_triangles
from .reach import pair_blocks
from .skin import skin_walk

#: Hairs of one triangle whose joint box is tested against a listed face before each hair's own.
RUN = 16
#: Fraction of a face's size within which a segment counts as meeting it (above, below or beside).
MARGIN = 1e-5
#: Fraction of a triangle's size within which a corner counts as on its plane (not above it), and a
#: hair's point as dipping to it: the rounding of coplanar faces decides nothing.
FLAT = 1e-7
#: Up to this many (triangle, triangle) or (triangle, corner) pairs the table looks at every one; above,
#: it takes them in blocks of space (:func:`.reach.pair_blocks`).
DENSE_PAIRS = 1 << 22
#: (triangle, corner) heights and (triangle, triangle) flags a small mesh's table makes at once.
DENSE_BLOCK = 1 << 17
#: (hair, face) pairs tested at once: the temporaries stay small (fresh memory costs page faults).
SLOTS_PER_BLOCK = 1 << 16
#: Turns tried (radians, ascending) for a hair that crosses; the first that clears is then refined
#: by halving towards the last that did not, :data:`REFINE` times.
TURNS = np.radians([4.0, 8.0, 16.0, 32.0, 64.0, 90.0])
REFINE = 3


@dataclass(frozen=True, eq=False)
class RisingFaces:
    """Per triangle, the faces within ``reach`` of it with a corner above its plane (CSR lists).

    Attributes
    ----------
    origin : (m, 3) corner 0 of every face; normal : (m, 3) unit face normals.
    dual1, dual2 : (m, 3) the dual basis of each face's edges from corner 0 (barycentric weights of
        corners 1 and 2 of a point in its plane are ``(q − origin)·dual``).
    size : (m,); level : (m,) the planes' offsets along their normals.
    first : (m + 1,) where each triangle's faces start in ``face`` (q,) int32.
    box32 : (14, m) float32 rows: each face's box (low, high: 3 each) widened by :data:`MARGIN` of
        its size and rounded outwards, its normal (3), the normal's magnitudes (3), level, and
        :data:`MARGIN` of its size. scale : the largest magnitude of a corner's coordinate.
    """

    origin: np.ndarray
    normal: np.ndarray
    dual1: np.ndarray
    dual2: np.ndarray
    size: np.ndarray
    level: np.ndarray
    first: np.ndarray
    face: np.ndarray
    box32: np.ndarray
    scale: float

    @classmethod
    def of(cls, mesh: TriMesh, reach: float) -> "RisingFaces":
        """The lists for hairs up to ``reach`` (scene units) long: a face is listed for ``t`` when
        the triangles' bounding spheres lie within ``reach`` of each other and a corner of the face
        that is not one of ``t``'s lies above the plane of ``t``. Triangles of a closed convex piece
        of skin with no other within twice the reach (:func:`.convex.convex_triangles`) are left
        out at once: all of their piece lies on or below each one's plane (the pieces' convexity is
        exact, above means by more than :data:`FLAT`)."""
        triangles = np.asarray(mesh.triangles, dtype=np.int64)
        corners = np.asarray(mesh.points, dtype=np.float64)[triangles]
        walk = skin_walk(mesh)                  # the faces' planes and their edges' dual bases
        normal = walk.face_normal
        centre = corners.mean(axis=1)
        radius = row_norms(corners - centre[:, None]).max(axis=1, initial=0.0)
        size = np.maximum(2.0 * radius, 1e-300)
        level = np.einsum("ij,ij->i", corners[:, 0], normal)
        # A triangle of a convex piece of skin alone within the reach lists nothing, and is listed
        # by none: every face within its reach lies on that piece, on or below its plane.
        # A face of no area (its corners on a line) has no inside to cross: its edges are its
        # neighbours'.
        kept = np.flatnonzero(~convex_triangles(mesh, reach) & (np.abs(normal).sum(axis=1) > 0.0))
        t, f = _rising_pairs(np.asarray(mesh.points, dtype=np.float64), triangles[kept], normal[kept],
                             level[kept], centre[kept], radius[kept], float(reach))
        t, f = kept[t], kept[f]
        pad = (MARGIN * size)[:, None]
        low, high = (corners.min(axis=1) - pad).T, (corners.max(axis=1) + pad).T
        box32 = np.concatenate([np.nextafter(low.astype(np.float32), np.float32(-np.inf)),
                                np.nextafter(high.astype(np.float32), np.float32(np.inf)), normal.T,
                                np.abs(normal.T), level[None], MARGIN * size[None]]).astype(np.float32)
        return cls(corners[:, 0].copy(), normal, walk.dual1, walk.dual2, size, level,
                   np.searchsorted(t, np.arange(len(corners) + 1)), f.astype(np.int32), box32,
                   float(np.abs(corners).max(initial=0.0)))

    def listed(self, tri: np.ndarray) -> np.ndarray:
        """(k,) how many faces each triangle ``tri`` (k,) lists."""
        return np.take(self.first, tri + 1) - np.take(self.first, tri)


def _rising_pairs(points, triangles, normal, level, centre, radius, reach) -> tuple[np.ndarray, np.ndarray]:
    """(q,), (q,), sorted by t then f: every (t, f) of distinct triangles whose bounding spheres lie
    within ``reach`` and of which a corner of ``f`` not shared with ``t`` lies above the plane of
    ``t`` (``normal``, ``level`` (m,): the planes' offsets along it) by more than :data:`FLAT` of
    ``t``'s size. A small
    mesh's pairs come from every corner's height over every plane (rows of a face's corners ORed);
    a large one's in blocks of space (:func:`.reach.pair_blocks`)."""
    m = len(triangles)
    if not m:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    flat = FLAT * 2.0 * radius
    widest = float(radius.max(initial=0.0))
    parts = []
    if m * max(m, len(points)) <= DENSE_PAIRS:
        # Every corner's height over every plane (no BLAS product: its threads would spin beside
        # the growing ones), a block of corners at a time; a triangle's own corners lie on it.
        above = np.empty((len(points), m), dtype=bool)
        for rows in _blocks(len(points), DENSE_BLOCK // max(m, 1)):
            height = np.multiply.outer(points[rows, 0], normal[:, 0])
            for axis in (1, 2):
                height += np.multiply.outer(points[rows, axis], normal[:, axis])
            height -= level
            np.greater(height, flat, out=above[rows])
        above[triangles, np.arange(m)[:, None]] = False
        # Per face the planes one of its corners rises above (rows of its corners ORed), a block of
        # faces at a time, then the bounding spheres.
        for rows in _blocks(m, DENSE_BLOCK // max(m, 1)):
            rising = above[triangles[rows, 0]]
            rising |= above[triangles[rows, 1]]
            rising |= above[triangles[rows, 2]]
            f, t = np.nonzero(rising)
            f += rows.start
            gap = np.take(centre, t, axis=0)
            gap -= np.take(centre, f, axis=0)
            near = row_norms(gap) <= reach + np.take(radius, t) + np.take(radius, f)
            parts.append((t[near], f[near]))
        t, f = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
        order = np.argsort(t.astype(np.int16) if m <= 1 << 15 else t, kind="stable")   # radix
        return t[order], f[order]
    # A large mesh block by block: the triangles of one cube against the points of the 27 about it
    # (reach.pair_blocks: every point within ``span`` of a block's centres is among its points, so
    # are the corners of every face within the reach of them), then the faces all of whose corners
    # are among those points (found from the points' fans), rows of their corners ORed.
    span = reach + 3.0 * widest
    corner_order = np.argsort(triangles.ravel(), kind="stable")
    fan_start = np.searchsorted(triangles.ravel()[corner_order], np.arange(len(points) + 1))
    local = np.full(len(points), -1, dtype=np.int64)
    for rows, cols in pair_blocks(centre, points, span):
        local[cols] = np.arange(len(cols))
        run, j = ragged_arange(fan_start[cols + 1] - fan_start[cols])
        faces = np.unique(corner_order[fan_start[cols][run] + j] // 3)
        corner = local[triangles[faces]]
        faces, corner = faces[(corner >= 0).all(axis=1)], corner[(corner >= 0).all(axis=1)]
        height = np.multiply.outer(normal[rows, 0], points[cols, 0])
        for axis in (1, 2):
            height += np.multiply.outer(normal[rows, axis], points[cols, axis])
        height -= level[rows, None]
        above = height > flat[rows, None]
        above[np.arange(len(rows))[:, None], local[triangles[rows]]] = False   # its own corners: on it
        rising = above[:, corner[:, 0]] | above[:, corner[:, 1]] | above[:, corner[:, 2]]
        t, f = np.nonzero(rising)
        t, f = rows[t], faces[f]
        keep = (t != f) & (row_norms(centre[t] - centre[f]) <= reach + radius[t] + radius[f])
        parts.append((t[keep], f[keep]))
        local[cols] = -1
    if not parts:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    t, f = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    order = np.lexsort((f, t))
    return t[order], f[order]


def _blocks(n: int, size: int) -> list[slice]:
    """``0 … n − 1`` in slices of ``size`` (at least 1)."""
    size = max(1, size)
    return [slice(at, min(at + size, n)) for at in range(0, n, size)]


def crossing_hairs(faces: RisingFaces, xyz: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which hairs cross the skin, and which dip to their root's plane (not decided here).

    Parameters
    ----------
    xyz : (3, n, k) float32 coordinates of polylines, the root first (a shorter hair repeats its
        tip): one (point, hair) grid per axis, as the hairs are drawn.
    tri : (k,) their roots' triangles.

    Returns
    -------
    crosses, dips : (k,) bool. A hair that ``dips`` has a point besides its root on or below its
    root's plane (the lists do not hold every face it may meet); it is not in ``crosses``.
    """
    k = xyz.shape[2]
    crosses = np.zeros(k, dtype=bool)
    if not k:
        return crosses, crosses.copy()
    # Every point but the root must lie above the root's plane: heights from the root's, which
    # lies on it (to its rounding: that is added, in float64).
    normal = np.take(faces.normal, tri, axis=0)
    own = np.einsum("ij,ij->i", xyz[:, 0].T - np.take(faces.origin, tri, axis=0), normal)
    n32 = normal.T.astype(np.float32)
    lowest = np.full(k, np.inf, dtype=np.float32)
    for j in range(1, xyz.shape[1]):
        np.minimum(lowest, ((xyz[:, j] - xyz[:, 0]) * n32).sum(axis=0), out=lowest)
    # Every hair's box (float32, exact: a min and a max round nothing).
    low, high = xyz.min(axis=1), xyz.max(axis=1)                      # (3, k)
    # Within FLAT of the plane counts as on it, and so does a float32 rounding of the coordinates
    # and of the points' offsets from the root. The farthest offset from the root along an axis is
    # to the box's side (rounding is monotonic and odd: the same float32 as the points' own).
    root = xyz[:, 0]
    reach = np.maximum(high - root, root - low).max(axis=0)
    slack = FLAT * np.take(faces.size, tri) + 1e-6 * (np.abs(xyz[:, 0]).max(axis=0) + 3.0 * reach)
    dips = lowest <= (slack - own).astype(np.float32)
    candidates = np.flatnonzero(~dips & (faces.listed(tri) > 0))
    if not len(candidates):
        return crosses, dips
    # The candidates by triangle, in runs of RUN slots (a triangle's last run repeats its last hair
    # in the slots it does not fill): every hair's box, each run's, each triangle's.
    order = candidates[np.argsort(tri[candidates], kind="stable")]
    sorted_tri = tri[order]
    tri_start = np.flatnonzero(np.r_[True, sorted_tri[1:] != sorted_tri[:-1]])
    tri_end = np.append(tri_start[1:], len(order))
    run_tri, j = ragged_arange(-(-(tri_end - tri_start) // RUN))
    run_start = tri_start[run_tri] + RUN * j
    slot = run_start[:, None] + np.arange(RUN)
    valid = slot < tri_end[run_tri][:, None]
    np.minimum(slot, tri_end[run_tri][:, None] - 1, out=slot)
    box = np.take(np.concatenate([low, high]), order[slot], axis=1)   # (6, runs, RUN)
    hairs = _boxes(box[0:3], box[3:6])                                # (12, runs, RUN)
    runs = _boxes(hairs[0:3].min(axis=2), hairs[3:6].max(axis=2))     # (12, runs)
    first_run = np.flatnonzero(np.r_[True, run_tri[1:] != run_tri[:-1]])
    groups = _boxes(np.minimum.reduceat(runs[0:3], first_run, axis=1),
                    np.maximum.reduceat(runs[3:6], first_run, axis=1))
    # The float32 tests' rounding, well within a unit in the 2^17th of the largest coordinate.
    scale = max(faces.scale, float(np.abs(runs[0:6]).max()))
    delta = np.float32(scale * 2.0 ** -17)
    # A face is tested against a box only where it met the box of the group the box belongs to.
    group, entry = _listed_pairs(faces, sorted_tri[tri_start])
    keep = _meets(np.take(groups, group, axis=1), np.take(faces.box32, np.take(faces.face, entry), axis=1),
                  delta)
    group, entry = group[keep], entry[keep]
    child, j = ragged_arange(np.append(first_run[1:], len(run_tri))[group] - first_run[group])
    run, entry = first_run[group][child] + j, entry[child]
    keep = _meets(np.take(runs, run, axis=1), np.take(faces.box32, np.take(faces.face, entry), axis=1), delta)
    run, entry = run[keep], entry[keep]
    # Then hair by hair, a few thousand (run, face) pairs at a time: small temporaries, reused.
    for at in _blocks(len(run), SLOTS_PER_BLOCK // RUN):
        r, face = run[at], np.take(faces.face, entry[at])
        meets = _meets(np.take(hairs, r, axis=1), np.take(faces.box32, face, axis=1)[:, :, None], delta)
        meets &= valid[r]
        pair, s = np.nonzero(meets)
        hair, face = order[slot[r[pair], s]], face[pair]
        crosses[hair[_segments_meet(faces, face, xyz, hair)]] = True
    return crosses, dips


def _boxes(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(12, …) float32 rows of boxes: low, high, middle and half size (3 each)."""
    middle, half = high + low, high - low
    middle *= np.float32(0.5)
    half *= np.float32(0.5)
    return np.concatenate([low, high, middle, half])


def _listed_pairs(faces: RisingFaces, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q,), (q,): every (index into ``tri``, entry of its list)."""
    row, j = ragged_arange(faces.listed(tri))
    return row, np.take(faces.first, tri[row]) + j


def _meets(box: np.ndarray, face: np.ndarray, delta: np.float32) -> np.ndarray:
    """(…) bool: boxes (:func:`_boxes` rows) overlap the boxes of faces (:attr:`RisingFaces.box32`
    rows, broadcasting against them) and straddle their planes, in float32: the faces' boxes are
    rounded outwards, the planes' test widened by ``delta``."""
    meets = box[0] <= face[3]
    for axis in range(3):
        if axis:
            meets &= box[axis] <= face[3 + axis]
        meets &= box[3 + axis] >= face[axis]
    offset = box[6] * face[6]
    spread = box[9] * face[9]
    for axis in (1, 2):
        offset += box[6 + axis] * face[6 + axis]
        spread += box[9 + axis] * face[9 + axis]
    offset -= face[12]
    np.abs(offset, out=offset)
    spread += face[13]
    spread += delta
    return meets & (offset <= spread)


def _segments_meet(faces: RisingFaces, face: np.ndarray, xyz: np.ndarray, hair: np.ndarray) -> np.ndarray:
    """(q,) bool: some segment of the polylines ``xyz[:, :, hair]`` ((3, n, k) float32) meets face
    ``face`` (q,)."""
    normal = np.take(faces.normal, face, axis=0)
    height = -np.take(faces.level, face)
    height = np.broadcast_to(height, (xyz.shape[1], len(face))).copy()
    for axis in range(3):
        height += np.take(xyz[axis], hair, axis=1) * normal[:, axis]
    touch = MARGIN * np.take(faces.size, face)
    a, b = height[:-1], height[1:]
    s, q = np.nonzero((np.minimum(a, b) <= touch) & (np.maximum(a, b) >= -touch))
    ha, hb = a[s, q], b[s, q]
    # The segment's point of height 0 (its start where it lies along the plane), in the face?
    span = ha - hb
    share = np.clip(np.divide(ha, span, out=np.zeros_like(ha), where=np.abs(span) > 0.0), 0.0, 1.0)
    start = xyz[:, s, hair[q]].T.astype(np.float64)
    point = start + share[:, None] * (xyz[:, s + 1, hair[q]].T - start) - np.take(faces.origin, face[q], axis=0)
    f = face[q]
    b1 = np.einsum("ij,ij->i", point, np.take(faces.dual1, f, axis=0))
    b2 = np.einsum("ij,ij->i", point, np.take(faces.dual2, f, axis=0))
    inside = (b1 >= -MARGIN) & (b2 >= -MARGIN) & (b1 + b2 <= 1.0 + MARGIN)
    meets = np.zeros(len(face), dtype=bool)
    meets[q[inside]] = True
    return meets


def turn_until_clear(faces: RisingFaces, tri: np.ndarray, draw) -> np.ndarray:
    """(k,) radians that hairs on triangles ``tri`` (k,), which cross the skin as drawn, turn up in
    their own plane to clear it: the least of :data:`TURNS` that clears every face, refined towards
    the one below it :data:`REFINE` times; NaN for a hair that none clears (or that dips then).

    ``draw(rows, turn)`` gives the (3, n, len(rows)) grid of hairs ``rows`` (indices into ``tri``)
    turned up by ``turn`` (len(rows),) radians more than drawn (:func:`crossing_hairs`' ``xyz``).
    """
    k = len(tri)
    clear_at = np.full(k, np.nan)
    below = np.zeros(k)
    if not k:
        return clear_at
    # Every turn of the ladder at once (a hair's answer does not depend on the others drawn with
    # it): the least that clears, and the one below it.
    rows = np.tile(np.arange(k), len(TURNS))
    crosses, dips = crossing_hairs(faces, draw(rows, np.repeat(TURNS, k)), tri[rows])
    done = (~crosses & ~dips).reshape(len(TURNS), k)
    least = np.argmax(done, axis=0)
    cleared = done[least, np.arange(k)]
    clear_at[cleared] = TURNS[least[cleared]]
    below[cleared] = np.where(least[cleared] > 0, TURNS[np.maximum(least[cleared] - 1, 0)], 0.0)
    rows = np.flatnonzero(cleared)
    for _ in range(REFINE):
        if not len(rows):
            break
        middle = 0.5 * (below[rows] + clear_at[rows])
        crosses, dips = crossing_hairs(faces, draw(rows, middle), tri[rows])
        done = ~crosses & ~dips
        clear_at[rows[done]] = middle[done]
        below[rows[~done]] = middle[~done]
    return clear_at


_TABLES = PerObject()


def rising_faces(mesh: TriMesh, reach: float) -> RisingFaces:
    """The mesh's :class:`RisingFaces` for ``reach``, built once per mesh and reach."""
    return _TABLES.get(mesh, lambda: RisingFaces.of(mesh, reach), float(reach))
