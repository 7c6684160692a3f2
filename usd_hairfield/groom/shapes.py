"""Hair shapes: linear polylines in the plane of the skin normal and the field direction.

A hair is ``bends + 1`` straight pieces. Its elevation above the skin (degrees from the tangent
plane, towards the normal) starts at the lift angle; every bend turns it by ``bendAngle``, the
first away from the skin and the next ones back and forth (a zigzag alternates sides); a gentle
``droop`` lowers it by up to that many degrees from root to tip. Elevations stay within
[0°, 180°], so a hair never dives back into the skin. The first segment is exactly at the lift
angle and starts exactly at the root.

All per-hair randomness is a hash of the hair's index and the plan's salt, so a hair comes out the
same in whatever chunk it is grown.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .presets import HairType

if TYPE_CHECKING:
    from .streamlines import Skin

#: How much a piece's length varies between pieces of one hair (± fraction of the mean).
PIECE_JITTER = 0.3
#: Sizes are drawn from normal distributions cut at ±2.5 standard deviations and at this fraction
#: of the mean (never ≤ 0).
SIZE_FLOOR = 0.25
SIZE_CUT = 2.5
#: Tips are not drawn thinner than this (µm) unless the hair itself is thinner: the thinnest mouse
#: hairs are about this at the tip, and thinner curves only alias in a render.
MIN_WIDTH_UM = 5.0
#: Fewest segments per hair: straight hairs still show their droop and taper.
MIN_SEGMENTS = 4


@dataclass(frozen=True, eq=False)
class TypeTable:
    """Per-type shape parameters as arrays (one entry per type), in scene units and radians.

    ``tip_taper`` is ``tipTaper``, tip diameter / root diameter. ``one_size``: one size draw per hair
    (its follicle's size) sets both its length and its diameter, each within its type's distribution,
    so a larger follicle grows a longer, thicker hair [S07 in :mod:`.presets`]; otherwise the two
    are drawn independently.
    """

    length_mean: np.ndarray
    length_std_dev: np.ndarray
    diameter_mean: np.ndarray
    diameter_std_dev: np.ndarray
    bends: np.ndarray
    bends_max: np.ndarray
    bend_angle: np.ndarray
    tip_taper: np.ndarray
    droop: np.ndarray
    min_width: float
    one_size: bool = False

    @classmethod
    def of(cls, types: tuple[HairType, ...], mm_per_unit: float, length_scale: float,
           one_size: bool = False) -> "TypeTable":
        """Convert mm and µm to scene units and degrees to radians."""
        col = {attr: np.array([getattr(t, attr) for t in types], dtype=np.float64)
               for attr in ("length_mean", "length_std_dev", "diameter_mean", "diameter_std_dev", "bends",
                            "bends_max", "bend_angle", "tip_taper", "droop")}
        length = length_scale / mm_per_unit
        diameter = 1e-3 / mm_per_unit
        return cls(col["length_mean"] * length, col["length_std_dev"] * length,
                   col["diameter_mean"] * diameter, col["diameter_std_dev"] * diameter,
                   col["bends"].astype(np.int64), col["bends_max"].astype(np.int64),
                   np.radians(col["bend_angle"]), col["tip_taper"], np.radians(col["droop"]),
                   MIN_WIDTH_UM * diameter, one_size)


def segments_per_piece(pieces: np.ndarray, least: int = MIN_SEGMENTS) -> np.ndarray:
    """Segments each piece gets so that a hair has at least ``least`` segments."""
    return np.maximum(1, (least + pieces - 1) // pieces)


def mean_points_per_hair(types: tuple[HairType, ...], laid: np.ndarray | None = None) -> float:
    """Share-weighted mean number of curve points per hair of these types, of which the shares
    ``laid`` ((T,), 0 for none) are streamlines (at least ``LAID_SEGMENTS`` segments)."""
    shares = np.array([t.fraction for t in types], dtype=np.float64)
    laid = np.zeros(len(types)) if laid is None else np.asarray(laid, dtype=np.float64)
    points = [(1.0 - share) * np.mean(1 + (p := np.arange(t.bends, t.bends_max + 1) + 1) * segments_per_piece(p))
              + share * np.mean(1 + p * segments_per_piece(p, LAID_SEGMENTS))
              for t, share in zip(types, laid)]
    return float(shares @ points / shares.sum()) if shares.sum() > 0 else float(np.mean(points))


def hair_uniforms(salt: int, hair: np.ndarray, stream: np.ndarray | int, dtype=np.float64) -> np.ndarray:
    """Uniform numbers in [0, 1) keyed by (salt, hair index, stream): splitmix64 of the key.

    ``dtype=np.float32`` keeps the hash's top 24 bits instead of 53: the same number rounded down
    to float32, at half the memory traffic.
    """
    # The key made in one array of the broadcast shape: converting a grid of streams to uint64
    # first, then adding and xoring into new arrays, cost as much as the hash itself.
    z = np.add(np.asarray(hair, dtype=np.uint64) * np.uint64(64), stream, dtype=np.uint64, casting="unsafe")
    z ^= np.uint64(salt)
    # In place, with one scratch array: these run on (segment, hair) grids.
    z += np.uint64(0x9E3779B97F4A7C15)
    scratch = np.right_shift(z, np.uint64(30), out=np.empty_like(z))
    z ^= scratch
    z *= np.uint64(0xBF58476D1CE4E5B9)
    np.right_shift(z, np.uint64(27), out=scratch)
    z ^= scratch
    z *= np.uint64(0x94D049BB133111EB)
    np.right_shift(z, np.uint64(31), out=scratch)
    z ^= scratch
    bits = 24 if np.dtype(dtype) == np.float32 else 53
    z >>= np.uint64(64 - bits)
    # Below 2**53 the signed view converts to float faster than uint64 does, to the same value.
    uniform = z.view(np.int64).astype(dtype)
    uniform *= dtype(1.0 / (1 << bits))
    return uniform


def _normal(salt: int, hair: np.ndarray, stream: int) -> np.ndarray:
    """Standard normal numbers, float32 (Box–Muller on streams ``stream`` and ``stream + 1``).

    float32 logarithms and cosines are an order of magnitude cheaper, and sizes cut at 2.5
    standard deviations need no more than 24 bits.
    """
    u1 = np.float32(1.0) - hair_uniforms(salt, hair, stream, np.float32)
    u2 = hair_uniforms(salt, hair, stream + 1, np.float32)
    return np.sqrt(np.float32(-2.0) * np.log(u1)) * np.cos(np.float32(2.0 * np.pi) * u2)


def _size(mean: np.ndarray, std: np.ndarray, salt: int, hair: np.ndarray, stream: int) -> np.ndarray:
    """Normal sizes cut at ``SIZE_CUT`` standard deviations and at ``SIZE_FLOOR`` of the mean."""
    z = np.clip(_normal(salt, hair, stream), -SIZE_CUT, SIZE_CUT)
    return np.maximum(mean + std * z, SIZE_FLOOR * mean)


def grow_shapes(root: np.ndarray, direction: np.ndarray, normal: np.ndarray, type_id: np.ndarray,
                hair: np.ndarray, salt: int, table: TypeTable, lift: float, skin: "Skin | None" = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Polylines of hairs.

    Parameters
    ----------
    root : (h, 3) float64 root positions, scene units.
    direction, normal : (h, 3) unit tangent field direction and unit skin normal at the roots.
    type_id : (h,) int index into ``table``.
    hair : (h,) int64 index of each hair in its plan (keys its random numbers).
    salt : the plan's random salt.
    table : per-type parameters.
    lift : radians between the skin and the first segment.
    skin : where given, the hairs it picks are grown over it as streamlines
        (:class:`.streamlines.Skin`, at least ``LAID_SEGMENTS`` segments each), and the others drawn
        in their root's frame clear their root's face; without it every hair is drawn in its frame.

    Returns
    -------
    points : (P, 3) float32 scene units, the root first.
    counts : (h,) int32 points per hair.
    widths : (P,) float32 diameters in scene units, tapering from root to tip.
    """
    # The type table is read a dozen times per hair: intp indices gather three times as fast.
    type_id = np.asarray(type_id, dtype=np.intp)
    length = _size(table.length_mean[type_id], table.length_std_dev[type_id], salt, hair, 0)
    diameter = _size(table.diameter_mean[type_id], table.diameter_std_dev[type_id], salt, hair,
                     0 if table.one_size else 2)
    spread = table.bends_max[type_id] - table.bends[type_id] + 1
    bends = table.bends[type_id] + np.minimum((hair_uniforms(salt, hair, 4) * spread).astype(np.int64),
                                              spread - 1)
    laid = skin.too_long(length) if skin is not None else np.zeros(len(type_id), dtype=bool)
    pieces = bends + 1
    counts = hair_point_counts(pieces, laid)
    # One output for both groups, each hair's run at its place in hair order: no merging copy.
    out = Curves(counts)
    drawn = np.flatnonzero(~laid) if laid.any() else slice(None)
    lowest = lift - np.minimum(table.droop[type_id], lift)
    tilt = skin.tilt(lowest[drawn], drawn) if skin is not None else None
    # Two groups, each on its own (segment, hair) grid: the streamlines' longer columns do not
    # lengthen the grid of the others, and a hair's bytes do not depend on its group's longest hair.
    # float32 at once, the drawn points' precision, one contiguous row per coordinate: the group's
    # copies hold half the memory and broadcast along the grids' rows.
    root32, direction32, normal32 = (np.ascontiguousarray(a[drawn].T, dtype=np.float32)
                                     for a in (root, direction, normal))
    xyz = _drawn(root32, direction32, normal32, type_id[drawn], hair[drawn], salt, table,
                 lift, length[drawn], diameter[drawn], pieces[drawn], tilt, out.part(drawn), skin is not None)
    if skin is not None:
        # Long straight hairs go through the streamlines' last pass too (a fold, a leg by the belly
        # may lie in their way); the others are turned up where they cross the skin.
        rows = np.arange(len(type_id))[drawn]
        checked = length[rows] > skin.coat.checked_length
        long = rows[checked]
        skin.keep_runs_outside(long, out.points, out.start[long], counts[long], 0.5 * diameter[long])
        short = np.flatnonzero(~checked)          # among the drawn hairs

        def turned(at: np.ndarray, turn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """The points (runs) and grid coordinates of drawn hairs ``short[at]`` turned up by
            ``turn`` radians more."""
            k, r = short[at], rows[short[at]]
            curves = Curves(counts[r])
            grid = _drawn(root32[:, k], direction32[:, k], normal32[:, k], type_id[r], hair[r], salt,
                          table, lift, length[r], diameter[r], pieces[r],
                          turn + (tilt[k] if tilt is not None else 0.0), curves.part(slice(None)), True)
            return curves.points, grid

        r = rows[short]
        skin.keep_drawn_outside(out.points, out.start[r], counts[r],
                                xyz if len(short) == xyz.shape[2] else xyz[:, :, short], r,
                                0.5 * diameter[r], turned)
    rows = np.flatnonzero(laid)
    if len(rows):
        grid = _segments(type_id[rows], hair[rows], salt, table, lift, length[rows], pieces[rows],
                         LAID_SEGMENTS)
        # Long hair lies down: its base elevation (the lift less the droop) settles towards the
        # skin from root to tip, the more the longer the hair is than a straight one may be there
        # — a hair just past that length keeps its look, a hair five times as long lies along the
        # body. The bends keep their angle on top.
        settle = lowest[rows] * np.clip(1.0 - skin.free(rows) / length[rows], 0.0, 1.0)
        np.subtract(grid.elevation, grid.along[:-1] * settle.astype(np.float32), out=grid.elevation)
        lines = skin.lay(rows, grid.seg_length.T, grid.elevation.T, grid.along.T, 0.5 * diameter[rows])
        part = out.part(rows)
        for axis in range(3):
            part.put_points(axis, lines[:, :, axis].T)
        part.put_widths(_widths(grid.along, diameter[rows], type_id[rows], table))
    return out.points, counts, out.widths


def hair_point_counts(pieces: np.ndarray, laid: np.ndarray) -> np.ndarray:
    """(h,) int32 points of hairs with ``pieces`` pieces: streamlines (``laid``) have at least
    :data:`LAID_SEGMENTS` segments, the others :data:`MIN_SEGMENTS`."""
    least = np.where(laid, LAID_SEGMENTS, MIN_SEGMENTS)
    return (pieces * segments_per_piece(pieces, least) + 1).astype(np.int32)


class Curves:
    """The float32 ``points`` (P, 3) and ``widths`` (P,) of hairs with ``counts`` (h,) points,
    filled group by group (:meth:`part`)."""

    def __init__(self, counts: np.ndarray):
        self.counts = counts
        self.start = np.cumsum(counts, dtype=np.int64) - counts
        self.points = np.empty((int(counts.sum()), 3), dtype=np.float32)
        self.widths = np.empty(len(self.points), dtype=np.float32)

    def part(self, rows) -> "_Part":
        """The output of hairs ``rows`` ((k,) ascending, or ``slice(None)`` for all)."""
        return _Part(self, rows)


class _Part:
    """Where the points of a group's (point, hair) grid go, hair after hair: ``source`` the flat
    index in the grid of every point the group outputs, ``at`` where they go in the output (a slice
    when the group is every hair: its points are the output's)."""

    def __init__(self, curves: Curves, rows):
        self.curves = curves
        counts = curves.counts[rows]
        point = np.arange(counts.max(initial=0))[:, None]
        # The grid's (point, hair) mask read through its transpose: hair after hair.
        kept = (point < counts).T
        self.source = np.arange(kept.size).reshape(kept.T.shape).T[kept]
        self.at = slice(None) if isinstance(rows, slice) else (curves.start[rows] + point).T[kept]

    def put_points(self, axis: int, grid: np.ndarray) -> None:
        """Coordinate ``axis`` of the (points, k) grid's points."""
        self.curves.points[self.at, axis] = np.take(grid.ravel(), self.source)

    def put_widths(self, grid: np.ndarray) -> None:
        self.curves.widths[self.at] = np.take(grid.ravel(), self.source)


#: Least segments of a streamline: no longer than about a tenth of the hair (SPEC §9).
LAID_SEGMENTS = 10
#: Hairs grown at once within a chunk (``coat.grow_chunk``): their (segment, hair) temporaries stay
#: in the processor's caches. A million mouse hairs grow 2.2× faster in blocks of 64k than at once,
#: byte for byte the same (``benchmarks/RESULTS.md``).
GROW_BLOCK = 65_536


@dataclass(frozen=True, eq=False)
class _Grid:
    """Hairs' segments on a (segment, hair) grid, float32: ``seg_length`` (S, h) scene units (0 past
    a hair's end), ``elevation`` (S, h) radians over the tangent plane, ``along`` (S + 1, h) the
    fraction of the length travelled at every point. A row holds one segment (or point) of every
    hair: the per-hair numbers broadcast along it, and its operations run over the whole block."""

    seg_length: np.ndarray
    elevation: np.ndarray
    along: np.ndarray


def _segments(type_id, hair, salt, table, lift, length, pieces, least=MIN_SEGMENTS) -> _Grid:
    """The segments of hairs with ``pieces`` pieces (bends + 1), at least ``least`` per hair."""
    h = len(type_id)
    per_piece = segments_per_piece(pieces, least)
    segments = pieces * per_piece
    bend = np.minimum(table.bend_angle[type_id], np.pi - lift)
    droop = np.minimum(table.droop[type_id], lift)

    # (segment, hair) grids in float32, the output's precision: offsets of a few mm lose nothing
    # the output keeps. Sums run down each column, so a hair's bytes do not depend on its chunk.
    j = np.arange(segments.max(initial=0), dtype=np.int32)[:, None]
    valid = j < segments
    piece = j // per_piece.astype(np.int32)          # int32 divides twice as fast
    weight = hair_uniforms(salt, hair, 16 + piece, np.float32)
    weight *= np.float32(2.0 * PIECE_JITTER)
    weight += np.float32(1.0 - PIECE_JITTER)
    weight *= valid
    weight /= per_piece.astype(np.float32)
    # The running sum's last row is the whole weight (padding adds exact zeros, whatever the
    # chunk's longest hair), so the fractions of the length come from one sequential sum per hair.
    reach = running_sum(weight, np.empty_like(weight))
    inv_total = np.float32(1.0) / reach[-1:]
    along = np.empty((len(j) + 1, h), dtype=np.float32)     # fraction travelled at every point
    along[0] = 0.0
    np.multiply(reach, inv_total, out=along[1:])
    # Elevation of every segment; the first one's is exactly the lift (its start fraction is 0).
    elevation = np.where((piece & 1).astype(bool), (lift + bend).astype(np.float32), np.float32(lift))
    reach -= weight
    reach *= inv_total
    reach *= droop.astype(np.float32)
    elevation -= reach
    weight *= (length * inv_total).astype(np.float32)          # the segments' lengths
    return _Grid(weight, elevation, along)


def running_sum(steps: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out`` (S, h) filled with the running sums of ``steps`` (S, h) down its columns, in order:
    ``np.cumsum(steps, axis=0)`` to the bit, one row (a step of every hair) at a time — numpy's
    cumulative sum along the short axis of a grid costs ten times as much."""
    out[:1] = steps[:1]
    for row in range(1, len(steps)):
        np.add(out[row - 1], steps[row], out=out[row])
    return out


def _drawn(root, direction, normal, type_id, hair, salt, table, lift, length, diameter, pieces, tilt,
           part: "_Part", keep: bool = False) -> np.ndarray | None:
    """Hairs drawn in their root's frame, written into ``part``; ``root``, ``direction`` and
    ``normal`` (3, h) float32, one row per coordinate; ``tilt`` (h,) radians added to the
    elevations of a hair (None or 0: as drawn). With ``keep``, returns the (3, points, h) float32
    coordinates of the (point, hair) grid (a shorter hair's column repeats its tip)."""
    grid = _segments(type_id, hair, salt, table, lift, length, pieces)
    elevation = grid.elevation
    if tilt is not None:
        turned = np.flatnonzero(tilt > 0.0)
        elevation[:, turned] += tilt[turned].astype(np.float32)

    # Offsets along the field direction and along the normal at every point, 0 at the root.
    n_points, h = grid.along.shape
    ahead = np.empty((n_points, h), dtype=np.float32)
    up = np.empty((n_points, h), dtype=np.float32)
    ahead[0] = up[0] = 0.0
    step = np.cos(elevation)
    step *= grid.seg_length
    running_sum(step, ahead[1:])
    np.sin(elevation, out=step)
    step *= grid.seg_length
    running_sum(step, up[1:])
    del step, elevation

    # Points one coordinate at a time on the (point, hair) grid, then gathered hair after hair.
    xyz = np.empty((3,) + ahead.shape, dtype=np.float32) if keep else None
    coordinate, rise = np.empty_like(ahead), np.empty_like(up)
    for axis in range(3):
        if keep:
            coordinate = xyz[axis]
        np.multiply(ahead, direction[axis], out=coordinate)
        coordinate += np.multiply(up, normal[axis], out=rise)
        coordinate += root[axis]             # + 0 at the root: exactly the root
        part.put_points(axis, coordinate)
    del ahead, up, coordinate, rise           # before the widths' temporaries
    part.put_widths(_widths(grid.along, diameter, type_id, table))
    return xyz


def _widths(along, diameter, type_id, table) -> np.ndarray:
    """The fractions travelled (points, h) become the widths in place: d (1 − (1 − tip_taper) ·
    along²), floored."""
    along *= along
    along *= -(1.0 - table.tip_taper[type_id]).astype(np.float32)
    along += np.float32(1.0)
    along *= diameter.astype(np.float32)
    return np.maximum(along, np.minimum(diameter, table.min_width).astype(np.float32), out=along)
