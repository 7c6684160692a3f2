"""The last pass of long hair: no point inside the skin, every point its radius above the faces (SPEC §9).

The streamline's walk keeps a hair clear of the skin below it, but not of skin elsewhere: a hair from
an ear may pass through the head beside it. This pass re-walks each hair's polyline from its root,
segment by segment and vectorised over hairs: each segment keeps its drawn length and direction from
the (possibly moved) previous point; where its end lies inside the skin or closer to the faces than
the hair's radius, it is lifted to that clearance along its nearest face's normal and the segment
is turned towards the lifted end at its own length (a few rounds; then along that normal).

Inside means behind the nearest face (among faces equally near, the one the point lies most squarely
in front of or behind: at an edge or corner that one decides the side), so an open skin's back
counts as inside too. Nearest faces come from a uniform grid over the triangles whose cells are at
least as wide as the longest segment plus the clearance: a segment's end with no face in its 27
cells cannot have crossed the skin from its start, which was outside, so it needs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..memo import PerObject
from ..mesh.closest import closest_on_triangles
from ..mesh.geometry import median_edge_length, normalize_rows, row_norms, triangle_normals
from ..mesh.topology import TriMesh
from ..ragged import bounded_runs, padded_runs, ragged_arange

#: Rounds of lift and turn back to the segment's length; a segment still low after them leaves its
#: start along its end's nearest face's normal (every segment keeps its length).
ROUNDS = 3
#: Points whose nearest faces are looked for at once, and their candidate (point, face) pairs at
#: most (a point at least): bound the memory of their pairs.
POINTS_PER_BLOCK = 4096
PAIRS_PER_BLOCK = 1 << 21
#: (triangle, cell) entries of a grid's lists made at once (bounds the memory of building them).
ENTRIES_PER_BLOCK = 1 << 22
_OFFSETS = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class FaceGrid:
    """The mesh's triangles by the cube ``cell`` wide their centroid lies in.

    Attributes
    ----------
    corners : (m, 3, 3) triangle corners; normal : (m, 3) unit face normals.
    centre, radius : (m, 3), (m,) each triangle's bounding sphere about its centroid.
    low : (3,) the grid's corner; shape : (3,) cells along each axis; cell : cube width, scene units.
    key : (c,) the cells listing a triangle, ascending; first : (c + 1,) where each one's triangles
        start in ``triangle`` (CSR): those whose bounding box overlaps the cell or one of its
        neighbours, ascending.
    """

    corners: np.ndarray
    normal: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    low: np.ndarray
    shape: np.ndarray
    cell: float
    key: np.ndarray
    first: np.ndarray
    triangle: np.ndarray
    finer: "FaceGrid | None" = None

    @classmethod
    def of(cls, mesh: TriMesh, reach: float, finer: "FaceGrid | None" = None) -> "FaceGrid":
        """The grid for finding every face within ``reach`` (scene units) of a point: cells that
        wide (at least a hundredth of the mesh's size), each listing the triangles whose bounding
        box overlaps it or one of its 26 neighbours, so a point's one cell lists all it needs."""
        corners = mesh.points[mesh.triangles].astype(np.float64)
        centre = corners.mean(axis=1)
        radius = row_norms(corners - centre[:, None]).max(axis=1, initial=0.0)
        extent = np.ptp(corners.reshape(-1, 3), axis=0).max(initial=0.0) if len(corners) else 1.0
        cell = max(float(reach), 0.01 * float(extent), 1e-12)
        # One cell of margin all round: every listed cell lies inside the grid.
        low = (corners.min(axis=(0, 1)) if len(corners) else np.zeros(3)) - cell
        lo = np.floor((corners.min(axis=1) - low) / cell).astype(np.int64) - 1
        span = np.floor((corners.max(axis=1) - low) / cell).astype(np.int64) + 2 - lo
        shape = (lo + span).max(axis=0, initial=0) + 1
        key, first, triangle = _cell_lists(lo, span, shape)
        return cls(corners, triangle_normals(mesh), centre, radius, low, shape, cell, key, first, triangle, finer)

    def nearest(self, q: np.ndarray, beyond: np.ndarray | bool = False
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nearest face point of points ``q`` (k, 3) among the faces in their 27 cells.

        Returns ``found`` (k,) bool (a face within the cells' width; none is reported beyond it,
        but for the points ``beyond`` ((k,) bool, or one for all): for those the nearest listed
        face), ``closest`` (k, 3) the point on it and
        ``normal`` (k, 3) the face's normal (see the module docstring for faces equally near).

        With a :attr:`finer` grid (itself perhaps with a finer one), its cells answer first: a
        point whose nearest face there lies within its cell width has every face as near in its
        lists, so the answer is this grid's (the same bytes) from far fewer pairs; only the others
        are looked up here.
        """
        found = np.zeros(len(q), dtype=bool)
        closest, normal = np.zeros((len(q), 3)), np.zeros((len(q), 3))
        rest = np.arange(len(q))
        if self.finer is not None and len(q):
            found, closest, normal = self.finer.nearest(q)
            far = row_norms(q - closest) * (1 + 1e-6) + 1e-12 > self.finer.cell
            rest = np.flatnonzero(~found | far)
            found[rest] = False
        # Blocks of points whose candidate pairs stay bounded (each point's answer is its own): a
        # point counts as at least a block's share of the pairs, so no block has more points either.
        pairs = np.maximum(self._listed(q[rest])[1], PAIRS_PER_BLOCK // POINTS_PER_BLOCK)
        for run in bounded_runs(pairs, PAIRS_PER_BLOCK):
            at = rest[run]
            found[at], closest[at], normal[at] = self._nearest(q[at])
        # Every face within a cell's width of a point is listed in its cell, not every one beyond:
        # a farther nearest listed face need not be the nearest, nor the side of it the point's side.
        far = row_norms(q[rest] - closest[rest]) > self.cell * (1 + 1e-9)
        found[rest] &= ~far | np.broadcast_to(beyond, len(q))[rest]
        return found, closest, normal

    def _nearest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        row, tri = self._pairs(q)
        # Lower bounds of each pair's distance: from the point to the disc about the triangle's
        # centroid, in its plane, that holds it. The pair of the least bound measured exactly bounds
        # each point's answer above: only the pairs whose lower bound is below that are measured
        # exactly, a few per point.
        gap = q[row] - self.centre[tri]
        height = np.einsum("ij,ij->i", gap, self.normal[tri])
        across = np.maximum(np.sqrt(np.maximum(np.einsum("ij,ij->i", gap, gap) - height * height, 0.0))
                            - self.radius[tri], 0.0)
        lower = np.sqrt(height * height + across * across)
        first = _first_least(row, lower, len(q))
        point = closest_on_triangles(q[row[first]], *(self.corners[tri[first], k] for k in range(3)))
        upper = np.full(len(q), np.inf)
        upper[row[first]] = row_norms(q[row[first]] - point)
        keep = lower <= upper[row] * (1 + 1e-9) + 1e-12
        row, tri = row[keep], tri[keep]
        point = closest_on_triangles(q[row], *(self.corners[tri, k] for k in range(3)))
        gap = q[row] - point
        distance = row_norms(gap)
        squarely = np.abs(np.einsum("ij,ij->i", gap, self.normal[tri])) / np.maximum(distance, 1e-300)
        near = _row_least(row, distance, len(q))
        tie = distance <= near[row] * (1 + 1e-6) + 1e-12
        best = _first_least(row, -np.where(tie, squarely, -1.0), len(q))
        found = np.zeros(len(q), dtype=bool)
        closest, normal = np.zeros((len(q), 3)), np.zeros((len(q), 3))
        found[row[best]] = True
        closest[row[best]], normal[row[best]] = point[best], self.normal[tri[best]]
        return found, closest, normal

    def _pairs(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row, triangle) of every triangle listed in each point's cell, rows ascending."""
        start, count = self._listed(q)
        row, k = ragged_arange(count)
        return row, self.triangle[start[row] + k]

    def _listed(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the triangles listed in each point's cell start in :attr:`triangle`, and how many."""
        ijk = np.floor((q - self.low) / self.cell).astype(np.int64)
        valid = ((ijk >= 0) & (ijk < self.shape)).all(axis=1)
        key = np.where(valid, (ijk[:, 0] * self.shape[1] + ijk[:, 1]) * self.shape[2] + ijk[:, 2], -1)
        at = np.minimum(np.searchsorted(self.key, key), len(self.key) - 1)
        listed = (self.key[at] == key) if len(self.key) else np.zeros(len(q), dtype=bool)
        start = self.first[at] if len(self.key) else np.zeros(len(q), dtype=np.int64)
        return start, np.where(listed, self.first[np.minimum(at + 1, len(self.key))] - start, 0)


def _cell_lists(lo: np.ndarray, span: np.ndarray, shape: np.ndarray) -> tuple[np.ndarray, ...]:
    """The cells' triangle lists of :class:`FaceGrid` (``key``, ``first``, ``triangle`` int32) for
    triangles whose widened boxes start at cell ``lo`` (m, 3) and ``span`` (m, 3) cells: every
    (triangle, cell) by mixed-radix counting within each box, :data:`ENTRIES_PER_BLOCK` at a time
    (counted first, then filled), and only the cells listing a triangle kept."""
    per = span.prod(axis=1)
    blocks = bounded_runs(per, ENTRIES_PER_BLOCK)

    def cells(rows):
        tri, rank = ragged_arange(per[rows])
        s = span[rows][tri]
        ijk = lo[rows][tri] + np.stack([rank // (s[:, 1] * s[:, 2]), (rank // s[:, 2]) % s[:, 1], rank % s[:, 2]], axis=1)
        return rows[tri], (ijk[:, 0] * shape[1] + ijk[:, 1]) * shape[2] + ijk[:, 2]

    counted = [np.unique(cells(rows)[1], return_counts=True) for rows in blocks]
    key = np.unique(np.concatenate([k for k, _ in counted])) if counted else np.zeros(0, np.int64)
    filled = np.zeros(len(key) + 1, dtype=np.int64)
    for k, n in counted:
        filled[np.searchsorted(key, k) + 1] += n
    first = np.cumsum(filled)
    triangle = np.zeros(first[-1], dtype=np.int32)
    filled = first[:-1].copy()                 # where each cell's next triangle goes
    for rows in blocks:                        # blocks in triangle order: each list stays ascending
        tri, k = cells(rows)
        order = np.argsort(k, kind="stable")
        tri, at = tri[order], np.searchsorted(key, k[order])
        run = np.flatnonzero(np.r_[True, at[1:] != at[:-1]])
        rank = np.arange(len(at)) - np.repeat(run, np.diff(np.append(run, len(at))))
        triangle[filled[at] + rank] = tri
        np.add.at(filled, at[run], np.diff(np.append(run, len(at))))
    return key, first, triangle


def _row_least(row: np.ndarray, value: np.ndarray, rows: int) -> np.ndarray:
    """(rows,) the least ``value`` of every row of ``row`` (ascending), inf for rows absent: one
    ``reduceat`` over the rows' runs (``minimum.at`` costs several times more)."""
    least = np.full(rows, np.inf)
    if len(row):
        start = np.flatnonzero(np.r_[True, row[1:] != row[:-1]])
        least[row[start]] = np.minimum.reduceat(value, start)
    return least


def _first_least(row: np.ndarray, value: np.ndarray, rows: int) -> np.ndarray:
    """Index of the first least ``value`` of every row present in ``row`` (ascending)."""
    least = _row_least(row, value, rows)
    at = np.flatnonzero(value <= least[row])
    return at[np.r_[True, row[at][1:] != row[at][:-1]]] if len(at) else at


def keep_outside(grid: FaceGrid, points: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """(k, n, 3) float64 polylines ``points`` (k, n, 3), the root first, re-walked outside the skin.

    Every segment keeps its direction and length from the previous, possibly moved, point unless its
    end is inside or within ``clearance`` (k,) scene units of the faces: then it is lifted and turned
    (module docstring). Roots stay where they are. A point is looked at only when its start's
    distance from the skin (a lower bound, carried along) less the segment's length could be below
    the clearance: a hair standing off the skin costs nothing.
    """
    out = np.array(points, dtype=np.float64)
    p = out[:, 0].copy()
    away = np.zeros(len(p))                     # lower bound of each start's distance from the faces
    for j in range(1, out.shape[1]):
        step = points[:, j] - points[:, j - 1]
        length = row_norms(step)
        q = p + step
        away -= length
        rows = np.flatnonzero((length > 0.0) & (away < clearance))
        for round_ in range(ROUNDS + 1):
            low, distance, lifted, normal = _low(grid, q[rows], clearance[rows], length[rows])
            if round_ == 0:
                away[rows] = distance
            if not len(low):
                break
            rows = rows[low]
            away[rows] = 0.0
            # Towards the lifted end at the segment's length; a segment still low after that many
            # rounds (its way to the lifted end rounds a rim) leaves along that face's normal.
            heading = normalize_rows(lifted - p[rows], fallback=(0.0, 0.0, 1.0)) if round_ < ROUNDS else normal
            q[rows] = p[rows] + length[rows, None] * heading
        out[:, j] = p = q
    return out


def keep_runs_outside(grid: FaceGrid, points: np.ndarray, start: np.ndarray, counts: np.ndarray,
                      clearance: np.ndarray) -> None:
    """:func:`keep_outside` for hairs stored as runs of ``points`` (P, 3) float32, in place: hair
    ``i`` is ``points[start[i]:start[i] + counts[i]]``. Only the points it moves are written back, so
    every other point keeps its bytes."""
    if not len(start):
        return
    lines, at = padded_runs(points, start, counts)
    lines = lines.astype(np.float64)
    moved = keep_outside(grid, lines, clearance).astype(np.float32)
    changed = (moved != points[at]).any(axis=2)
    points[at[changed]] = moved[changed]


def _low(grid: FaceGrid, q: np.ndarray, clearance: np.ndarray, step: np.ndarray) -> tuple[np.ndarray, ...]:
    """The rows of points ``q`` inside or below ``clearance``; every point's distance from the faces
    (the grid's cell where none is within its cells: at least that); where the low ones lift to,
    ``clearance`` over their nearest face point along its face's normal; and that normal.

    A point is judged by the faces within a cell's width: one farther from all of them is outside
    when its segment (``step`` (k,) long) is shorter than the cell less the clearance, for the
    segment started outside. A longer segment (a long straight hair's) may end deep in the skin:
    its end is judged by the nearest face listed in its cell, as near as the grid knows."""
    found, closest, normal = grid.nearest(q, beyond=step > grid.cell - clearance)
    gap = q - closest
    distance = np.where(found, row_norms(gap), grid.cell)
    low = np.flatnonzero(found & ((np.einsum("ij,ij->i", gap, normal) < 0.0)
                                  | (distance < clearance * (1 - 1e-6))))
    return low, distance, closest[low] + clearance[low, None] * normal[low], normal[low]


_GRIDS = PerObject()
#: A grid answers through a finer one first where that one's cells are narrower by this factor.
FINER_EDGES = 1.5
#: The finer grids' cell widths, in median edges, finest first (on the long-haired mouse 1 and 2
#: edges made 55 candidate faces a point of 277, and grew 0.6× the time of the reach's grid alone).
FINER_WIDTHS = (1.0, 2.0)


def face_grid(mesh: TriMesh, reach: float, finer: bool = True) -> FaceGrid:
    """The mesh's :class:`FaceGrid` for ``reach``, built once per mesh and reach (every chunk of a
    coat asks for the same one; the answers do not depend on the cells' width beyond it, nor on the
    finer grids: without ``finer``, one level, cheaper to build for a few hairs' queries)."""
    def build() -> FaceGrid:
        # Hair lies close over the skin: most points' nearest face is within a typical edge or
        # two, which cells that wide answer (FaceGrid.nearest); the others ask the reach's cells.
        edge = median_edge_length(mesh)
        levels = None
        for width in FINER_WIDTHS if finer else ():
            if FINER_EDGES * width * edge < reach:
                levels = FaceGrid.of(mesh, width * edge, levels)
        return FaceGrid.of(mesh, reach, levels)

    reach = float(reach)
    return _GRIDS.get(mesh, build, (reach, bool(finer)))
