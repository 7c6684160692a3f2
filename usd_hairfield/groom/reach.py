"""Which hairs a straight line in the root's frame draws well, and which need the streamline.

A hair drawn in its root's frame rises at its elevation (the lift less the droop at least, the bends
only add) over the root's tangent plane, in the plane of the normal and its direction. Over convex
skin of curvature radius R the skin falls away below it by about ``r²/(2R)`` at a distance ``r``:
the hair never meets it again, and while the skin falls away by a small angle it still lies along
it. Two things need more (SPEC §9):

* **skin that rises** above the hair's lowest line within its reach — a concave fold, a leg beside
  the belly, the inside of a torus: the straight hair would meet it;
* **skin that falls away** steeply within its reach — a hair long against the curvature radius, which
  would stick out of the body at the silhouette instead of lying along it.

Both are read off the mesh once per coat: for every triangle and every sector of directions around
its centre, how far a straight hair can reach before the skin in that sector rises above the
line or falls below it (:class:`ReachTable`, from the mesh's points, a few per reach). Then deciding
for a hair is two look-ups. Near the root the polygonal face itself may rise across the hair's
path, against the smooth normal's tangent plane: :func:`root_tilt` turns such a hair up just enough
to clear its face — a few degrees, in its own plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..memo import PerObject
from ..mesh.geometry import normalize_rows, row_norms, vertex_normals
from ..mesh.topology import TriMesh

#: Sectors of directions around a triangle's centre; a hair looks at the two nearest its direction.
SECTORS = 16
#: Skin points sampled per reach (the candidates' spacing is the reach over this), at most every point.
SAMPLES_PER_REACH = 8
#: Skin that falls away by more than this (radians, seen from the centre, below its tangent plane)
#: within a hair's reach makes the hair long: about ``L > 2 FALL_ANGLE · R`` on a sphere.
FALL_ANGLE = np.radians(40.0)
#: Skin faces the same way as the root's when their normals' cosine is above this.
FACING = -0.5
#: Points nearer than this many times a triangle's size to its centre are left to the curvature
#: (and the root's tilt): on the mouse at lengthScale 1, 3 made 5 % of the hairs streamlines for
#: tips that graze a fold, 3.75 makes 1.6 % (sampled points inside the body: 0.45 % against 0.25 %;
#: all hairs straight: 0.51 %).
NEAR = 3.75
#: Skin rising to within this (radians) of a hair's lowest line meets it.
RISE_MARGIN = np.radians(0.0)
#: The least angle (radians) a hair keeps over its root's face: the polygonal skin is the skin.
FACE_CLEARANCE = np.radians(2.0)
#: A mesh with more than COARSER triangles per cube COARSE_CUBE skin samples' spacing wide has its
#: table made on one triangle per cube (:meth:`ReachTable.of`): on a sphere of 1.3M faces whose
#: hairs reach 60 edges, 60k stand-ins (the paper's models and the mouse at lengthScale 5 have
#: fewer than 4 triangles a cube: their tables are made triangle by triangle).
COARSE_CUBE = 0.5
COARSER = 4


@dataclass(frozen=True, eq=False)
class ReachTable:
    """How far straight hairs reach from each triangle before the skin asks for a streamline.

    Attributes
    ----------
    free : (m, SECTORS) scene units: from any point of triangle ``t`` heading into sector ``s``, a
        straight hair shorter than ``free[t, s]`` neither meets rising skin nor overhangs skin
        falling away (``inf``: nothing within the table's reach).
    first, second : (m, 3) unit tangent frame at every triangle's centre (sector 0 along ``first``).
    """

    free: np.ndarray
    first: np.ndarray
    second: np.ndarray

    @property
    def least(self) -> np.ndarray:
        """(m,) the shortest free length of every triangle over its sectors."""
        return self.free.min(axis=1, initial=np.inf)

    @classmethod
    def of(cls, mesh: TriMesh, reach: float, rise: float) -> "ReachTable":
        """The table for hairs up to ``reach`` long (scene units) whose lowest line rises at ``rise``
        (radians) over their root's tangent plane.

        On a mesh finer than the skin's samples (more than :data:`COARSER` triangles per cube
        :data:`COARSE_CUBE` samples' spacing wide) one triangle per cube stands for the others in
        it: each takes its stand-in's table and frame, less the farthest its corners lie from the
        stand-in's centre (not its own), with the lift and the fall judged less the most a normal
        in the cube turns from the stand-in's: the same skin seen from a little farther, a shorter
        free length. The pairs are looked at :data:`PAIRS_PER_BLOCK` at a time."""
        corners = mesh.points[mesh.triangles]
        centre = corners.mean(axis=1)
        normals = vertex_normals(mesh)
        normal = normalize_rows(normals[mesh.triangles].sum(axis=1))
        axis = np.eye(3)[np.argmin(np.abs(normal), axis=1)]
        first = normalize_rows(np.cross(normal, axis))
        second = np.cross(normal, first)
        samples = _samples(mesh.points, reach / SAMPLES_PER_REACH)
        stand, owner = _cubes(centre, COARSE_CUBE * reach / SAMPLES_PER_REACH)
        if len(centre) > COARSER * len(stand):
            tilt = np.zeros(len(stand))
            turn = np.arccos(np.clip(np.einsum("ij,ij->i", normal, normal[stand[owner]]), -1.0, 1.0))
            np.maximum.at(tilt, owner, turn)
        else:
            stand, owner, tilt = np.arange(len(centre)), np.arange(len(centre)), None
        # A root of triangle t is at most this far from its stand-in's centre (its own when alone).
        spread = row_norms(corners - centre[stand[owner]][:, None]).max(axis=1)
        free = np.full((len(stand), SECTORS), np.inf)
        radius = reach + float(spread.max(initial=0.0))
        if len(centre) and len(samples) and radius > 0.0:
            near = NEAR * row_norms(corners[stand] - centre[stand][:, None]).max(axis=1)
            _blocked_reach(free, centre[stand], normal[stand], first[stand], second[stand], near, tilt,
                           normals, samples, mesh.points, radius, rise)
        # From any point of the triangle, not only its centre: a root is up to ``spread`` away.
        free = np.maximum(free[owner] - spread[:, None], 0.0)
        return cls(free, first[stand[owner]], second[stand[owner]])

    def too_long(self, tri: np.ndarray, direction: np.ndarray, length: np.ndarray) -> np.ndarray:
        """(h,) bool: hairs of ``length`` (h,) from ``tri`` along ``direction`` longer than their
        :meth:`free_length`; only those longer than their triangle's :attr:`least` look it up."""
        longer = length > self.least[tri]
        rows = np.flatnonzero(longer)
        longer[rows] = length[rows] > self.free_length(tri[rows], direction[rows])
        return longer

    def free_length(self, tri: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(h,) how long a straight hair from triangle ``tri`` heading along ``direction`` may be."""
        x = np.einsum("ij,ij->i", direction, self.first[tri])
        y = np.einsum("ij,ij->i", direction, self.second[tri])
        angle = (np.arctan2(y, x) + np.pi) * (SECTORS / (2.0 * np.pi))
        sector = np.minimum(angle.astype(np.int64), SECTORS - 1)
        # The neighbouring sector on the side the direction is nearer: the hair sees ±half a sector.
        other = (sector + np.where(angle - sector < 0.5, -1, 1)) % SECTORS
        return np.minimum(self.free[tri, sector], self.free[tri, other])


#: (triangle, sample) pairs looked at at once by matrix products: all of a small mesh's, and on a
#: large one those of the triangles in one cube a reach wide against the samples in the 27 cubes
#: about it (faster so than searching the pairs out one by one: on a sphere of 327,680 faces whose
#: hairs reach 26 edges, 3.5 s against 15 s).
DENSE_PAIRS = 1 << 22


def _blocked_reach(free: np.ndarray, centre: np.ndarray, normal: np.ndarray, first: np.ndarray,
                   second: np.ndarray, near: np.ndarray, tilt: np.ndarray | None, normals: np.ndarray,
                   samples: np.ndarray, points: np.ndarray, radius: float, rise: float) -> None:
    """Lower ``free`` (k, SECTORS) in place to the distance of every blocking skin sample from each
    centre (k, 3) in its sector, past ``near`` (k,); ``tilt`` (k,) radians taken off the lift and
    the fall (None: none). Blocks of centres against their candidate samples
    (:func:`pair_blocks`); the minimum does not depend on them."""
    at = points[samples]
    for rows, cols in pair_blocks(centre, at, radius):
        i, j, x, y, height, flat, falls = _rising_or_falling(centre[rows], normal[rows], first[rows],
                                                      second[rows], at[cols], radius, rise,
                                                      None if tilt is None else tilt[rows])
        i, j = rows[i], cols[j]
        # Skin falls away only where it faces the same way: the far side of a leg or an ear
        # lies below the tangent plane too, and a straight hair passes far over it.
        falls = np.flatnonzero(falls)
        blocked = np.ones(len(i), dtype=bool)
        blocked[falls] = np.einsum("ij,ij->i", normals[samples[j[falls]]], normal[i[falls]]) > FACING
        blocked = np.flatnonzero(blocked)
        i, x, y, height, flat = i[blocked], x[blocked], y[blocked], height[blocked], flat[blocked]
        distance = np.hypot(flat, height)
        far = distance > near[i]
        np.minimum.at(free.reshape(-1), i[far] * SECTORS + _sector(x[far], y[far]), distance[far])


def pair_blocks(centre: np.ndarray, points: np.ndarray, radius: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(rows, cols): blocks of the centres and the points each block is measured against, every
    point within ``radius`` of a centre among its block's, at most about :data:`DENSE_PAIRS`
    (rows × cols) a block: all at once when that few, else the centres of each cube ``radius``
    wide (in runs) against the points in the 27 cubes about it."""
    if len(centre) * len(points) <= DENSE_PAIRS:
        return [(np.arange(len(centre)), np.arange(len(points)))]
    low = np.minimum(centre.min(axis=0), points.min(axis=0))
    dims = np.floor((np.maximum(centre.max(axis=0), points.max(axis=0)) - low) / radius).astype(np.int64) + 3
    key = lambda cell: (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]  # noqa: E731
    point_key = key(np.floor((points - low) / radius).astype(np.int64) + 1)
    by_point = np.argsort(point_key, kind="stable")
    point_key = point_key[by_point]
    centre_key = key(np.floor((centre - low) / radius).astype(np.int64) + 1)
    by_centre = np.argsort(centre_key, kind="stable")
    cells, begin = np.unique(centre_key[by_centre], return_index=True)
    end = np.append(begin[1:], len(centre))
    # The 27 cubes about a cube are 9 runs of 3 consecutive keys: each run's points are consecutive.
    column = np.array([(dx * dims[1] + dy) * dims[2] for dx in (-1, 0, 1) for dy in (-1, 0, 1)])
    lo = np.searchsorted(point_key, cells[:, None] + column - 1)
    hi = np.searchsorted(point_key, cells[:, None] + column + 2)
    blocks = []
    for c in range(len(cells)):
        cols = np.sort(by_point[np.concatenate([np.arange(a, b) for a, b in zip(lo[c], hi[c])])])
        if not len(cols):
            continue
        rows = by_centre[begin[c]:end[c]]
        step = max(1, DENSE_PAIRS // len(cols))
        blocks.extend((np.sort(rows[k:k + step]), cols) for k in range(0, len(rows), step))
    return blocks


def _rising_or_falling(centre: np.ndarray, normal: np.ndarray, first: np.ndarray, second: np.ndarray,
                       points: np.ndarray, radius: float, rise: float, tilt: np.ndarray | None
                       ) -> tuple[np.ndarray, ...]:
    """The skin points within ``radius`` of each centre that rise above the line at ``rise``
    (radians, less ``tilt`` (k,) of each centre) or fall below :data:`FALL_ANGLE` (less the tilt),
    in that centre's frame, by matrix products in float32 (a table of hair lengths needs no more).

    Returns ``i``, ``j`` (q,) the centre and the point of each pair; ``x``, ``y``, ``height`` (q,)
    the point's offset along ``first``, ``second`` and ``normal`` (scene units); ``flat`` (q,)
    ``hypot(x, y)``; ``falls`` (q,) bool, the point falls (else it rises).
    """
    frame = np.concatenate([first, second, normal]).astype(np.float32)        # (3m, 3)
    offset = frame @ points.T.astype(np.float32)
    offset -= np.einsum("ij,ij->i", frame, np.tile(centre, (3, 1)).astype(np.float32))[:, None]
    x, y, height = np.split(offset, 3)
    close = x * x
    close += y * y
    close += height * height
    close = close < np.float32(radius * radius)
    flat = np.sqrt(x * x + y * y)
    # Slopes compared as tangents (no arctan over every pair). Within a couple of edges the
    # shape is the root face's (root_tilt): the points' angles there are the mesh's facets,
    # not the skin's bends.
    if tilt is None:
        lift, fall = np.tan(rise - RISE_MARGIN), np.tan(FALL_ANGLE)
    else:
        lift = np.tan(rise - RISE_MARGIN - tilt)[:, None]
        fall = np.tan(np.maximum(FALL_ANGLE - tilt, 0.0))[:, None]
    falls = height < -fall * flat
    i, j = np.nonzero(close & (falls | (height > lift * flat)))
    return i, j, x[i, j], y[i, j], height[i, j], flat[i, j], falls[i, j]


def _sector(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    angle = (np.arctan2(y, x) + np.pi) * (SECTORS / (2.0 * np.pi))
    return np.minimum(angle.astype(np.int64), SECTORS - 1)


def _samples(points: np.ndarray, spacing: float) -> np.ndarray:
    """(k,) indices of the mesh's points, one per cube ``spacing`` wide where they lie closer: the skin's shape at
    the scale of a hair costs the same on a fine mesh as on a coarse one."""
    return np.sort(_cubes(points, spacing)[0])


def _cubes(points: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """(k,) the first of ``points`` (n, 3) in every occupied cube ``spacing`` wide, and (n,) every
    point's cube among them (every point its own cube when ``spacing`` is not positive)."""
    if not spacing > 0.0 or not len(points):
        return np.arange(len(points)), np.arange(len(points))
    cell = np.floor((points - points.min(axis=0)) / spacing).astype(np.int64)
    _, first, owner = np.unique(cell, axis=0, return_index=True, return_inverse=True)
    return first, owner.reshape(-1)


def face_slope(face_normal: np.ndarray, direction: np.ndarray, normal: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """(h,), (h,): how a face of normal ``face_normal`` (h, 3) lies across hairs' planes, as the
    cosines ``ahead`` (direction·N) and ``up`` (normal·N) of the hairs' unit ``direction`` and
    smooth ``normal`` (h, 3) with it; :func:`may_tilt` and :func:`root_tilt` read them."""
    return (np.einsum("ij,ij->i", direction, face_normal), np.einsum("ij,ij->i", normal, face_normal))


def root_tilt(ahead: np.ndarray, up: np.ndarray, lowest: np.ndarray) -> np.ndarray:
    """(h,) radians to turn hairs up so their lowest line clears their root's face (0 for most).

    A hair's plane holds its smooth normal and its direction; the root's face (N), tilted against
    the smooth tangent plane, rises across that plane by ``−atan2(direction·N, normal·N)``, from
    :func:`face_slope`'s ``ahead`` and ``up`` (h,). A hair whose ``lowest`` elevation (radians) is
    less than that, plus up to :data:`FACE_CLEARANCE`, is turned up by the difference.
    """
    rise = -np.arctan2(ahead, up)
    # The clearance grows with the rise from 0: a flat face (a plane) leaves every hair as drawn.
    return np.maximum(rise + np.clip(rise, 0.0, FACE_CLEARANCE) - lowest, 0.0)


def may_tilt(ahead: np.ndarray, up: np.ndarray, lowest: np.ndarray) -> np.ndarray:
    """(h,) bool: the hairs :func:`root_tilt` may turn up (every one it does), from
    :func:`face_slope`'s ``ahead`` and ``up`` (h,) and no arctangent: the face rises across a hair's
    plane by more than the least rise that turns it (half its lowest elevation, or that less the
    clearance)."""
    least = np.where(lowest <= 2.0 * FACE_CLEARANCE, 0.5 * lowest, lowest - FACE_CLEARANCE)
    return (up <= 0.0) | (-ahead > up * np.tan(least) - 1e-9)


def face_lean(mesh: TriMesh, field, face_normal: np.ndarray, neighbour: np.ndarray,
              concave: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m,), (m, 3) radians: bounds on :func:`root_tilt`'s rise plus clearance for any root of each
    triangle against its own face, and against the face across each of its ``concave`` (m, 3)
    edges (``neighbour`` (m, 3); −inf across the others: past a ridge the skin falls below the
    root's face, which every hair clears).

    A root's smooth normal is a positive blend of its corners' (``field.normals`` at the corners),
    so it leans from a face's normal ``face_normal`` (m, 3) no more than the farthest corner's,
    and the face rises across a hair's plane by at most that lean.
    """
    m = len(mesh.triangles)
    corner = np.asarray(field.normals(mesh, np.repeat(np.arange(m), 3), np.tile(np.eye(3), (m, 1))),
                        dtype=np.float64).reshape(m, 3, 3)
    own = np.einsum("mki,mi->mk", corner, face_normal).min(axis=1, initial=1.0)
    across = np.einsum("mki,mfi->mf", corner[:, :1], face_normal[np.maximum(neighbour, 0)])
    for k in (1, 2):
        across = np.minimum(across, np.einsum("mi,mfi->mf", corner[:, k], face_normal[np.maximum(neighbour, 0)]))
    lean = np.arccos(np.clip(np.concatenate([own[:, None], across], axis=1), -1.0, 1.0))
    lean += np.minimum(lean, FACE_CLEARANCE)
    return lean[:, 0], np.where(concave, lean[:, 1:], -np.inf)


_TABLES = PerObject()


def reach_table(mesh: TriMesh, reach: float, rise: float) -> ReachTable:
    """The mesh's :class:`ReachTable` for ``reach`` and ``rise``, built once per mesh and coat
    (every chunk of a coat asks for the same one)."""
    return _TABLES.get(mesh, lambda: ReachTable.of(mesh, reach, rise), (float(reach), float(rise)))
