"""Hair grown as a streamline lifted off the skin (SPEC §9), step by step, vectorised over hairs.

A hair's shape (:mod:`.shapes`) gives every segment a length and an elevation (the lift, the bends,
the droop). The hairs :mod:`.reach` picks — long against the skin's curvature, or where their straight
line would meet the skin again — are grown one segment at a time, all of them at once:

1. **Foot.** The foot of the segment's start is known: the previous step walked it across the skin
   from the foot before (:mod:`.skin`), the root's triangle at first.
2. **Direction.** The field at the foot, in the plane of the smooth normal there: the segment leaves
   at its elevation over the foot's tangent plane, so a bend stays in the plane of the normal and the
   direction. Where the field turns abruptly within the tangent plane (a sink, a singular point) the
   hair goes on straight along the skin instead.
3. **Gravity** pulls the segment towards mesh-local down by ``gravity`` × the fraction of the hair
   already grown: stiff at the root, free towards the tip.
4. **Never through the skin.** One walk takes the segment's end to its foot; where the end lies less
   than the hair's radius over that face, the segment is turned towards the face's normal (about its
   start, in the plane of the segment and the normal) until it clears it: its length is kept.

Every step costs one walk and one field look-up for the hairs grown this way; the others are drawn
in their root's frame and pay nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh.geometry import median_edge_length, normalize_rows, project_to_tangent, row_norms
from ..mesh.topology import TriMesh
from ..ragged import padded_runs, ragged_arange
from .clearance import FaceGrid, face_grid, keep_outside, keep_runs_outside
from .convex import outside
from .crossing import crossing_hairs, rising_faces, turn_until_clear
from .reach import ReachTable, face_slope, may_tilt, root_tilt
from .skin import clamp_weights, skin_walk

#: A field that turns by more than this within the tangent plane over one step (cosine below) has
#: met a sink or a singular point: the hair goes on straight instead (SPEC §9).
SINGULAR_TURN = np.cos(np.radians(30.0))
#: Edges a foot may cross in one step, per typical edge length the step spans (and at least, at most):
#: a walk that runs out catches up on the next step.
MOVES_PER_EDGE, MIN_MOVES, MAX_MOVES = 3, 4, 16


@dataclass(frozen=True, eq=False)
class CoatSkin:
    """What every chunk of a coat shares to draw its hairs against the skin (built once per plan,
    :func:`.coat.coat_skin`).

    Attributes
    ----------
    reach : which hairs a straight line draws well (:class:`.reach.ReachTable`); None for a short
        coat (:func:`.coat.grows_over_skin`): every hair is drawn straight, turned up to clear the
        faces ahead (:meth:`Skin.tilt`); None under gravity too (every hair is a streamline).
    down : (3,) unit mesh-local −upAxis; gravity : 0…1 (every hair is a streamline under gravity).
    moves : edges a foot may cross per step (:func:`walk_moves`, the coat's).
    lean : (m,) and (m, 3) radians, the most any root's hair on each triangle may need to turn up
        for its face and for the face across each valley edge (:func:`.reach.face_lean`).
    face_reach : scene units, the reach of the skin's faces by grid cell for the last pass that
        keeps hair outside (:func:`.clearance.keep_outside`, :attr:`Skin.faces`); None for a short
        coat (no streamline, no straight hair longer than ``checked_length``).
    checked_length : scene units: straight hairs longer than this go through that pass (and every
        streamline); :func:`checked_length`.
    straight_reach : scene units, the longest straight hair not checked so: those are decided on
        their points against the faces rising within that reach (:meth:`Skin.keep_drawn_outside`).
    pass_cell : scene units, the cells of the last pass's grid for straight hairs no turn clears.
    convex : (m,) bool, the triangles whose hairs kept over their faces' planes need no pass
        (:func:`.convex.convex_triangles`); None with no pass.
    """

    reach: ReachTable | None
    down: np.ndarray
    gravity: float
    moves: int
    lean: tuple[np.ndarray, np.ndarray]
    face_reach: float | None
    checked_length: float
    straight_reach: float
    pass_cell: float
    convex: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Skin:
    """What drawing one chunk's hairs against the skin needs: the mesh, its field and the roots.

    Attributes
    ----------
    mesh : the skin; field : its field (``normals`` and ``directions``).
    triangle, barycentric : (h,) and (h, 3) the roots; root : (h, 3) their positions;
    direction, normal : (h, 3) the field's unit direction and the smooth normal at the roots.
    coat : the coat's tables (:class:`CoatSkin`), the same for every chunk.
    """

    mesh: TriMesh
    field: object
    triangle: np.ndarray
    barycentric: np.ndarray
    root: np.ndarray
    direction: np.ndarray
    normal: np.ndarray
    coat: CoatSkin

    @property
    def faces(self) -> FaceGrid:
        """The last pass's grid, built the first time a hair needs the pass (once per mesh)."""
        return face_grid(self.mesh, self.coat.face_reach)

    def too_long(self, length: np.ndarray) -> np.ndarray:
        """(h,) bool: the hairs of ``length`` (h,) scene units a straight line does not draw well —
        every hair under gravity."""
        if self.coat.gravity > 0.0:
            return np.ones(len(self.triangle), dtype=bool)
        if self.coat.reach is None:
            return np.zeros(len(self.triangle), dtype=bool)
        return self.coat.reach.too_long(self.triangle, self.direction, length)

    def keep_runs_outside(self, rows: np.ndarray, points: np.ndarray, start: np.ndarray,
                          counts: np.ndarray, clearance: np.ndarray) -> None:
        """:func:`.clearance.keep_runs_outside` against this skin, for hairs ``rows`` drawn in their
        root's frame, but those :func:`.convex.outside` over their root's face."""
        if not len(rows):
            return
        need = np.ones(len(rows), dtype=bool)
        on = np.flatnonzero(self.coat.convex[self.triangle[rows]])
        if len(on):
            lines = padded_runs(points, start[on], counts[on])[0].astype(np.float64)
            need[on] = ~outside(self.mesh, self.triangle[rows[on]], lines, clearance[on])
        if need.any():
            keep_runs_outside(self.faces, points, start[need], counts[need], clearance[need])

    def keep_drawn_outside(self, points: np.ndarray, start: np.ndarray, counts: np.ndarray,
                           xyz: np.ndarray, rows: np.ndarray, clearance: np.ndarray, draw) -> None:
        """Straight hairs ``rows`` (k,), stored as runs ``points[start:start + counts]`` (P, 3) float32
        and drawn on the (3, points, k) grid ``xyz``, that cross the skin are turned up in their own
        plane just enough to clear it (:func:`.crossing.turn_until_clear`; ``draw(at, turn)`` gives
        the runs and the grid of hairs ``at`` (indices into ``rows``) turned up by ``turn`` radians
        more); the few that no turn clears, or whose points dip to their root's plane, go through
        the last pass (:func:`.clearance.keep_runs_outside`, ``clearance`` (k,) their radii). In
        place; every other hair keeps its bytes."""
        if not len(rows):
            return
        faces = rising_faces(self.mesh, self.coat.straight_reach)
        tri = np.take(self.triangle, rows)
        crosses, dips = crossing_hairs(faces, xyz, tri)
        bad = np.flatnonzero(crosses)
        turn = turn_until_clear(faces, tri[bad], lambda at, t: draw(bad[at], t)[1])
        cleared = np.flatnonzero(np.isfinite(turn))
        if len(cleared):
            moved = bad[cleared]
            run, offset = ragged_arange(counts[moved])
            points[start[moved][run] + offset] = draw(moved, turn[cleared])[0]
        rest = np.sort(np.concatenate([np.delete(bad, cleared), np.flatnonzero(dips)]))
        if len(rest):
            # One level of cells: a finer one answers the same, and costs more than these few hairs.
            keep_runs_outside(face_grid(self.mesh, self.coat.pass_cell, finer=False), points, start[rest],
                              counts[rest], clearance[rest])

    def free(self, rows: np.ndarray) -> np.ndarray:
        """(k,) scene units: how long a straight hair may be from roots ``rows`` along their
        direction (:meth:`.reach.ReachTable.free_length`); 0 under gravity."""
        if self.coat.gravity > 0.0:
            return np.zeros(len(rows))
        return self.coat.reach.free_length(self.triangle[rows], self.direction[rows])

    def tilt(self, lowest: np.ndarray, rows) -> np.ndarray:
        """(k,) radians that hairs ``rows`` (an index or a slice) drawn in their root's frame, whose
        lowest elevation is ``lowest`` (k,) radians, turn up to clear their root's face, and the
        face ahead where they leave it across a valley (which rises into their way)."""
        tilt = np.zeros(len(lowest))
        tri = self.triangle[rows]
        hair = np.arange(len(self.triangle))[rows]
        neighbour = skin_walk(self.mesh).neighbour
        own, valley = self.coat.lean
        # Only a root whose face (or valley neighbour) leans away from its corners' normals by about
        # the hair's lowest angle can need it (:attr:`CoatSkin.lean`), and of those only the hairs whose
        # plane the face rises across (:func:`.reach.may_tilt`): the others skip the arctangents.
        at = np.flatnonzero(np.take(own, tri) + 1e-9 > lowest)
        self._turn_up(tilt, at, np.take(tri, at), hair, lowest)
        for corner in range(3):
            at = np.flatnonzero(np.take(valley[:, corner], tri) + 1e-9 > lowest)
            self._turn_up(tilt, at, np.take(neighbour[:, corner], np.take(tri, at)), hair, lowest,
                          leaving=corner)
        return tilt

    def _turn_up(self, tilt: np.ndarray, at: np.ndarray, face: np.ndarray, hair: np.ndarray,
                 lowest: np.ndarray, leaving: int | None = None) -> None:
        """Raise ``tilt[at]`` (rows ``at`` (k,) of hairs ``hair``) to what clearing ``face`` (k,) asks
        of those whose planes it may rise across enough to turn them up (:func:`.reach.may_tilt`);
        with ``leaving``, of those only the hairs that leave their root's triangle by the edge
        opposite that corner (the face across it is ahead of them alone)."""
        walk = skin_walk(self.mesh)
        # Rows are gathered by np.take: several times faster than fancy indexing, the same values.
        roots = np.take(hair, at)
        direction = np.take(self.direction, roots, axis=0)
        ahead, up = face_slope(np.take(walk.face_normal, face, axis=0), direction,
                               np.take(self.normal, roots, axis=0))
        low = np.take(lowest, at)
        rises = np.flatnonzero(may_tilt(ahead, up, low))
        if leaving is not None:
            roots, direction = np.take(roots, rises), np.take(direction, rises, axis=0)
            leaves = walk.exit_corner(np.take(self.triangle, roots), np.take(self.barycentric, roots, axis=0),
                                      direction) == leaving
            rises = rises[leaves]
        at = np.take(at, rises)
        turn = root_tilt(np.take(ahead, rises), np.take(up, rises), np.take(low, rises))
        tilt[at] = np.maximum(tilt[at], turn)

    def lay(self, rows: np.ndarray, seg_length: np.ndarray, elevation: np.ndarray,
            along: np.ndarray, clearance: np.ndarray) -> np.ndarray:
        """(k, S + 1, 3) float64 points of hairs ``rows`` grown over the skin (see
        :func:`lay_streamlines`), then kept outside all of it (:func:`.clearance.keep_outside`), but
        those :func:`.convex.outside` over their feet on a convex piece. Short streamlines too: their
        walk keeps them over the skin below them, not off a fold beside it (on the mouse at
        lengthScale 2.5, 24 of the 39,254 points of its 3,578 streamlines shorter than
        :attr:`checked_length` lay inside the body before they went through the pass)."""
        lines, feet = lay_streamlines(self.mesh, self.field, self.triangle[rows], self.barycentric[rows],
                                      self.root[rows], seg_length, elevation, along, clearance, self.coat.down,
                                      self.coat.gravity, self.coat.moves)
        checked = np.arange(len(rows))
        on = checked[self.coat.convex[feet[:, 0]]]
        checked = np.setdiff1d(checked, on[outside(self.mesh, feet[on], lines[on], clearance[on])])
        if len(checked):
            lines[checked] = keep_outside(self.faces, lines[checked], clearance[checked])
        return lines


def lay_streamlines(mesh: TriMesh, field, tri: np.ndarray, bary: np.ndarray, root: np.ndarray,
                    seg_length: np.ndarray, elevation: np.ndarray, along: np.ndarray,
                    clearance: np.ndarray, down: np.ndarray, gravity: float, moves: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(k, S + 1, 3) float64 points of hairs grown over the skin, the root first, and (k, S + 1) the
    triangle of every point's foot (the root's for the root).

    Parameters
    ----------
    mesh, field : the skin and its field (``normals`` and ``directions``, see ``coat.FieldSampler``).
    tri, bary : (k,) and (k, 3) the roots' triangles and barycentric weights; root : (k, 3) positions.
    seg_length : (k, S) segment lengths, scene units (0 past a hair's end).
    elevation : (k, S) radians over the tangent plane at each segment's foot.
    along : (k, S + 1) fraction of the length travelled at every point.
    clearance : (k,) least height of a point over the faces, scene units (the hair's radius).
    down : (3,) unit mesh-local −upAxis; gravity : 0…1.
    moves : edges a foot may cross per step (:func:`walk_moves`).
    """
    walk = skin_walk(mesh)
    k, n_segments = seg_length.shape
    tri, bary = tri.copy(), bary.copy()
    p = root.astype(np.float64)
    points = np.empty((k, n_segments + 1, 3))
    points[:, 0] = p
    feet = np.empty((k, n_segments + 1), dtype=np.int64)
    feet[:, 0] = tri
    previous = None
    for j in range(n_segments):
        normal = np.asarray(field.normals(mesh, tri, bary), dtype=np.float64)
        direction = np.asarray(field.directions(mesh, tri, bary, normals=normal), dtype=np.float64)
        if previous is not None:
            ahead = normalize_rows(project_to_tangent(previous, normal), fallback=(0.0, 0.0, 0.0))
            straight = np.einsum("ij,ij->i", direction, ahead) < SINGULAR_TURN
            direction[straight] = ahead[straight]
        previous = direction
        e = elevation[:, j, None].astype(np.float64)
        step = np.cos(e) * direction + np.sin(e) * normal
        if gravity > 0.0:
            pull = gravity * along[:, j, None].astype(np.float64)
            step = normalize_rows((1.0 - pull) * step + pull * down, fallback=down)
        length = seg_length[:, j].astype(np.float64)
        q = p + length[:, None] * step
        tri, _ = walk.walk(q, tri, moves)
        low = walk.height(q, tri) < clearance
        if low.any():
            q[low] = _clear(walk, p[low], step[low], length[low], tri[low], clearance[low],
                            direction[low])
        bary = clamp_weights(walk.barycentric(q, tri))
        points[:, j + 1] = p = q
        feet[:, j + 1] = tri
    return points, feet


def _clear(walk, p, step, length, tri, clearance, fallback) -> np.ndarray:
    """Ends of segments from ``p`` turned towards their face's normal until ``clearance`` over it.

    The segment turns about its start in the plane of its direction and the face's normal, so
    its length and its heading along the skin are kept (exactly: no lift-and-rescale rounds).
    """
    normal = walk.face_normal[tri]
    rise = np.einsum("ij,ij->i", step, normal)
    base = walk.height(p, tri)
    safe_length = np.where(length > 0.0, length, 1.0)
    wanted = np.clip((clearance - base) / safe_length, -1.0, 1.0)
    flat = step - rise[:, None] * normal
    flat_norm = row_norms(flat)
    tangent = np.where((flat_norm > 1e-9)[:, None], flat / np.maximum(flat_norm, 1e-300)[:, None],
                       normalize_rows(project_to_tangent(fallback, normal)))
    turned = np.sqrt(1.0 - wanted * wanted)[:, None] * tangent + wanted[:, None] * normal
    return p + length[:, None] * np.where((wanted > rise)[:, None], turned, step)


def walk_moves(mesh: TriMesh, segment: float) -> int:
    """Edges a foot may cross per step: enough for a ``segment`` (scene units) over the mesh's median
    edge. Fixed per coat, so a hair's walk never depends on the other hairs of its chunk."""
    spans = float(segment) / max(median_edge_length(mesh), 1e-300)
    return int(np.clip(np.ceil(MOVES_PER_EDGE * spans), MIN_MOVES, MAX_MOVES))


#: Straight hairs longer than this many median edges go through the last pass (:func:`checked_length`).
CHECKED_EDGES = 5.0


def checked_length(mesh: TriMesh) -> float:
    """Scene units: straight hairs longer than :data:`CHECKED_EDGES` median edges are kept off all
    skin by the last pass, like every streamline; shorter ones are tested exactly against the faces
    that rise in their way (:mod:`.crossing`) and turned up where they cross one. Coats with no hair
    longer grow straight, but under gravity (:func:`.coat.grows_over_skin`): the pass costs its
    nearest-face queries on every point, the test a few (hair, face) pairs a hair."""
    return CHECKED_EDGES * median_edge_length(mesh)
