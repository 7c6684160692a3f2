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
