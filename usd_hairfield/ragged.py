"""Ragged arrays: runs of consecutive integers of given lengths, laid end to end (numpy only)."""

from __future__ import annotations

import numpy as np


def ragged_arange(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every run's index and the position within its run, for runs of the given lengths.

    Parameters
    ----------
    counts : (k,) non-negative int array, the length of each run.

    Returns
    -------
    run, offset : (counts.sum(),) int64 arrays: ``run`` repeats ``i`` ``counts[i]`` times and
        ``offset`` counts ``0 … counts[i] − 1`` beside it.
    """
    counts = np.asarray(counts, dtype=np.int64)
    run = np.repeat(np.arange(len(counts), dtype=np.int64), counts)
    offset = np.arange(len(run), dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    return run, offset


def bounded_runs(counts: np.ndarray, most: int) -> list[np.ndarray]:
    """Consecutive runs of the indices ``0 … k − 1`` whose ``counts`` (k,) add up to about ``most``
    each: a run ends where the running sum passes a multiple of ``most``, so one holds at least one
    index, and one index of more than ``most`` is a run of its own. Empty runs are left out."""
    ends = np.cumsum(np.asarray(counts, dtype=np.int64))
    total = int(ends[-1]) if len(ends) else 0
    cuts = np.unique(np.searchsorted(ends, np.arange(most, total, most), side="right"))
    return [run for run in np.split(np.arange(len(ends)), cuts) if len(run)]


def padded_runs(rows: np.ndarray, start: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Runs ``rows[start[i]:start[i] + counts[i]]`` (counts ≥ 1) as one (k, n, …) array, n the longest
    run, the shorter ones repeating their last row; and the (k, n) indices into ``rows`` it took."""
    if not len(start):
        return rows[:0][:, None], np.zeros((0, 1), dtype=np.int64)
    at = start[:, None] + np.minimum(np.arange(counts.max()), counts[:, None] - 1)
    return rows[at], at
