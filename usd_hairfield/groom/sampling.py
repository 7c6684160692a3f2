"""Small sampling helpers shared by the density, root and type stages."""

from __future__ import annotations

import numpy as np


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
