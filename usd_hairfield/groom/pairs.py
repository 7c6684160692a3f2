"""Pairs of points closer than a radius, by a grid of cubes at least one radius wide (numpy only).

Two points closer than the radius lie in the same cube or in neighbouring ones. The points are
sorted by cube; the cubes of a column along z are consecutive in that order, so the (up to three)
cubes a cube meets in a neighbouring column are found with one binary search and the two keys after
it. Every pair of points in two neighbouring cubes is then a candidate; the exact distance decides.
This is the roots' conflict search at every coat size (it finds the pairs a k-d tree would).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ragged import ragged_arange

#: Neighbouring columns ``(dx, dy)`` and the z steps wanted in each: half of the 26 neighbours
#: (each pair of cubes once) when a set is searched against itself, all 27 against another set.
_FORWARD = (((0, 0), (1,)), ((0, 1), (-1, 0, 1)), ((1, -1), (-1, 0, 1)), ((1, 0), (-1, 0, 1)),
            ((1, 1), (-1, 0, 1)))
_ALL = tuple(((dx, dy), (-1, 0, 1)) for dx in (-1, 0, 1) for dy in (-1, 0, 1))
#: Cubes per axis at most (2²⁰: keys below 2⁶³).
_MAX_CUBES_PER_AXIS = float(1 << 20)
#: Beyond every real cube key: pads the key list so that looking two cubes ahead never leaves it.
_PAST = np.iinfo(np.int64).max


@dataclass(frozen=True)
class _Cubes:
    """Points sorted by cube: ``order`` (points in cube order) and the ``points`` in that order, and
    per occupied cube its ``key`` (ascending), ``start`` in that order and point ``count``."""

    order: np.ndarray
    points: np.ndarray
    key: np.ndarray
    start: np.ndarray
    count: np.ndarray

    @classmethod
    def of(cls, points: np.ndarray, low: np.ndarray, cube: float, dims: np.ndarray) -> "_Cubes":
        cell = ((points - low) * (1.0 / cube)).astype(np.int64)
        cell += 1                                                           # a cube of margin
        keys = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
        order = np.argsort(keys)
        keys = keys[order]
        start = np.flatnonzero(np.concatenate([[True], keys[1:] != keys[:-1]]))
        return cls(order, points[order], keys[start], start, np.diff(np.append(start, len(keys))))


def close_pairs(points: np.ndarray, radius: float, others: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)`` of points closer than ``radius``.

    Without ``others``: pairs within ``points`` (k, 3), each once, ``i ≠ j``. With ``others`` (l, 3):
    every ``i`` into ``points`` and ``j`` into ``others``. The order of the pairs is unspecified.
    """
    both = points if others is None else np.concatenate([points, others])
    if len(points) == 0 or len(both) == 0 or not radius > 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    # Column by column: reductions along the short axis of an (n, 3) array are several times slower.
    low = np.array([both[:, k].min() for k in range(3)])
    high = np.array([both[:, k].max() for k in range(3)])
    # Cubes at least a radius wide; wider when the points span more than 2²⁰ radii, so that the
    # cube keys fit an int64 (more candidates then, the same pairs).
    cube = max(radius, float((high - low).max()) / _MAX_CUBES_PER_AXIS)
    dims = ((high - low) * (1.0 / cube)).astype(np.int64) + 3
    query = _Cubes.of(points, low, cube, dims)
    found = query if others is None else _Cubes.of(others, low, cube, dims)
    parts = []
    if others is None:
        several = np.flatnonzero(query.count > 1)
        i, j = _every_pair(query, several, query, several)
        parts.append((i[i < j], j[i < j]))
    padded = np.append(found.key, [_PAST] * 3)
    for (dx, dy), steps in (_FORWARD if others is None else _ALL):
        centre = query.key + (dx * dims[1] + dy) * dims[2]
        # The neighbouring column's cubes at z − 1, z, z + 1 are consecutive in key order: the first
        # key at or after the lowest wanted one, and the next two, hold every one that exists.
        same_column = others is None and (dx, dy) == (0, 0)                    # the next cube up
        first = (np.arange(1, len(found.key) + 1) if same_column
                 else np.searchsorted(found.key, centre + steps[0]))
        for ahead in range(len(steps)):
            at = first + ahead
            dz = padded[at] - centre
            hit = np.flatnonzero((dz >= steps[0]) & (dz <= steps[-1]))
            if len(hit):
                parts.append(_every_pair(query, hit, found, at[hit]))
    i = np.concatenate([p[0] for p in parts])
    j = np.concatenate([p[1] for p in parts])
    # Distances in cube order, where the two ends of a candidate lie close in memory too.
    gap = query.points[i] - found.points[j]
    close = np.einsum("ij,ij->i", gap, gap) < radius * radius
    return query.order[i[close]], found.order[j[close]]


def _every_pair(a: _Cubes, cubes_a: np.ndarray, b: _Cubes, cubes_b: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Every (point of cube ``cubes_a[k]``, point of cube ``cubes_b[k]``), as positions in the orders."""
    count_a, count_b = a.count[cubes_a], b.count[cubes_b]
    start_a, start_b = a.start[cubes_a], b.start[cubes_b]
    if not len(cubes_a) or (count_a.max() == 1 and count_b.max() == 1):
        return start_a, start_b
    n = count_a * count_b
    row, k = ragged_arange(n)
    return start_a[row] + k // count_b[row], start_b[row] + k % count_b[row]
