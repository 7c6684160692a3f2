"""Small sampling helpers shared by the density, root and type stages."""

from __future__ import annotations

import numpy as np

from ..ragged import ragged_arange


def allocate(total: int, weights: np.ndarray) -> np.ndarray:
    """Integer counts summing to ``total`` in proportion to ``weights`` (largest remainder)."""
    weights = np.asarray(weights, dtype=np.float64)
    if total <= 0 or weights.sum() <= 0:
        return np.zeros(len(weights), dtype=np.int64)
    quota = total * weights / weights.sum()
    counts = np.floor(quota).astype(np.int64)
    short = total - int(counts.sum())
    if short > 0:
        # Ties are broken by index (stable sort) so the allocation is deterministic.
        counts[np.argsort(-(quota - counts), kind="stable")[:short]] += 1
    return counts


def uniform_barycentric(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) barycentric coordinates of points uniformly distributed over a triangle."""
    r = rng.random((n, 2))
    s = np.sqrt(r[:, 0])
    return np.stack([1.0 - s, s * (1.0 - r[:, 1]), s * r[:, 1]], axis=1)


def lattice_barycentric(rng: np.random.Generator, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stratified points: ``counts[t]`` on triangle ``t``, each uniform in its own cell.

    A triangle cut ``k`` times along each side (``k = ⌈√counts[t]⌉``) is ``k²`` small triangles like
    it, in rows along the edge from corner 0 to corner 1 (row ``r`` holds ``2(k − r) − 1`` of them,
    pointing up and down in turn); an evenly spaced ``counts[t]`` of them, from a random start, get
    a point each. Unlike independent points no two crowd into one cell or leave one empty.

    Returns ``(triangle (N,) int64 index into counts, bary (N, 3))``, ``N = Σ counts``, triangle by
    triangle and row by row.
    """
    counts = np.asarray(counts, dtype=np.int64)
    # Exact: the square root of a perfect square is exact, that of any other integer no integer.
    k = np.ceil(np.sqrt(counts)).astype(np.int64)
    cells = k * k
    start = rng.integers(0, np.maximum(cells, 1))
    tri, i = ragged_arange(counts)
    # The i-th point's cell q is the first whose (q + 1)·counts + start reaches (i + 1)·k² (in
    # floats: integers below 2⁵³, and a quotient that is no integer lies 1/counts from one).
    k, size = k[tri], (1.0 / np.maximum(k, 1))[tri]
    q = np.floor(((i + 1) * cells[tri] - start[tri] - 1) / counts[tri]).astype(np.int64)
    # Rows 0 … r − 1 hold r(2k − r) = k² − (k − r)² cells (exact as above).
    row = (k - np.sqrt(k * k - q)).astype(np.int64)
    along = q - row * (2 * k - row)
    x, y = rng.random((2, len(q)))
    # Uniform in the cell's parallelogram, then folded into its upper (x + y ≤ 1) or lower half.
    flip = (x + y > 1.0) != (along & 1).astype(bool)
    x, y = np.where(flip, 1.0 - x, x), np.where(flip, 1.0 - y, y)
    bary = np.empty((len(q), 3))
    bary[:, 1] = ((along >> 1) + x) * size
    bary[:, 2] = (row + y) * size
    bary[:, 0] = np.maximum(1.0 - bary[:, 1] - bary[:, 2], 0.0)
    return tri, bary


def triangle_points(rng: np.random.Generator, counts: np.ndarray, stratified: bool
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``counts[t]`` points on triangle ``t``, stratified (:func:`lattice_barycentric`) or
    independent: ``(triangle (N,) int64 index into counts, bary (N, 3))``, triangle by triangle."""
    if stratified:
        return lattice_barycentric(rng, counts)
    return np.repeat(np.arange(len(counts)), counts), uniform_barycentric(rng, int(np.sum(counts)))


def spread(total: int, weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Integer counts summing to ``total``, each the floor or ceiling of its share of ``weights``.

    Systematic sampling with one random offset: unlike largest remainders it does not hand the
    leftovers to the first elements when many shares are equal and below one (small triangles).
    """
    weights = np.asarray(weights, dtype=np.float64)
    if total <= 0 or weights.sum() <= 0:
        return np.zeros(len(weights), dtype=np.int64)
    edges = np.floor(np.concatenate([[0.0], np.cumsum(weights)]) * (total / weights.sum()) + rng.random())
    counts = np.diff(edges).astype(np.int64)
    counts[-1] += total - int(counts.sum())          # float round-off in the cumulative sum
    return counts
