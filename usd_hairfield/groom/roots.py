"""Root placement: follicle-like blue noise (and the control experiment's white noise).

Blue noise by dart throwing over a fixed set of candidates: ``CANDIDATES_PER_HAIR`` white-noise
candidates per hair are drawn in proportion to the density, each gets a random priority and a
conflict radius ``α / √ρ`` from the local target density ``ρ``, and the greedy maximal set in
priority order — which is what sequential dart throwing would keep — is found in parallel rounds
(each round keeps every candidate that precedes all its undecided neighbours). The set then gets
exactly the asked count: the latest darts go, or the candidates farthest from any root join. Cost
and memory are linear in the hair count.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ConstraintError
from .density import DensityField
from .sampling import spread, uniform_barycentric

#: White-noise candidates drawn per root. Measured on a plane (coefficient of variation of the
#: nearest-neighbour distance; white noise gives 0.52): 2 → 0.18, 3 → 0.15 at 2× the cost.
CANDIDATES_PER_HAIR = 2
#: Conflict radius in units of the local mean spacing 1/√ρ, chosen so that the maximal set
#: overshoots the wanted count by ~5–10 %: the trim then removes the latest darts and no filling in
#: (which puts roots closer than the radius) is needed.
RADIUS_FACTOR = 0.53


def white_noise_roots(density: DensityField, n: int, rng: np.random.Generator
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` independent uniform roots with the given density (the paper's control experiment).

    Returns ``(tri (n,) int64, bary (n, 3) float64)``.
    """
    tri, bary = _draw(density, n, rng)
    pick = np.sort(rng.permutation(len(tri))[:n])
    return tri[pick], bary[pick]


def blue_noise_roots(density: DensityField, n: int, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` Poisson-disk-like roots with the given density (hairs/mm², relative when n is fixed).

    Returns ``(tri (n,) int64, bary (n, 3) float64)``, in no particular order.
    """
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    tri, bary = _draw(density, CANDIDATES_PER_HAIR * n, rng)
    mesh = density.mesh
    pos = np.einsum("ij,ijk->ik", bary, mesh.points[mesh.triangles[tri]])
    rho = n * density.at(tri, bary, pos) / density.expected_hairs        # target hairs/mm²
    radius = RADIUS_FACTOR / np.sqrt(np.maximum(rho, 1e-300)) / density.mm_per_unit
    priority = rng.permutation(len(tri))

    keep = _greedy_disks(pos, radius, priority)
    kept = np.flatnonzero(keep)
    if len(kept) > n:
        kept = kept[np.argsort(priority[kept], kind="stable")[:n]]
    elif len(kept) < n:
        rest = np.flatnonzero(~keep)
        gap = cKDTree(pos[kept]).query(pos[rest])[0] / radius[rest]
        kept = np.concatenate([kept, rest[np.argsort(-gap, kind="stable")[:n - len(kept)]]])
    kept.sort()
    return tri[kept], bary[kept]


def _greedy_disks(pos: np.ndarray, radius: np.ndarray, priority: np.ndarray) -> np.ndarray:
    """(c,) bool: the candidates sequential dart throwing in ``priority`` order keeps."""
    c = len(pos)
    a, b = _conflicts(pos, radius)
    a, b = np.concatenate([a, b]), np.concatenate([b, a])
    order = np.argsort(a, kind="stable")
    a, b = a[order], b[order]
    has = np.bincount(a, minlength=c) > 0
    starts = np.searchsorted(a, np.flatnonzero(has))

    undecided, kept = np.ones(c, dtype=bool), np.zeros(c, dtype=bool)
    big = np.iinfo(np.int64).max
    while undecided.any():
        # A candidate wins when it comes before every undecided rival; rivals of winners drop out.
        first = np.full(c, big)
        if len(a):
            first[has] = np.minimum.reduceat(np.where(undecided[b], priority[b], big), starts)
        win = undecided & (priority < first)
        kept |= win
        undecided &= ~win
        undecided[a[win[b]]] = False
    return kept


def _conflicts(pos: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(a, b)`` of candidates closer than the mean of their radii, each pair once."""
    octave = np.floor(np.log2(radius / radius.min())).astype(np.int64)
    if octave.max() == 0:
        a, b = cKDTree(pos).query_pairs(radius.max(), output_type="ndarray").T
    else:
        # Radii spanning octaves: search each octave's pairs with lower octaves at its own radius,
        # so that dense places are not searched at the radius of sparse ones.
        parts_a, parts_b = [], []
        for level in np.unique(octave):
            here, below = np.flatnonzero(octave == level), np.flatnonzero(octave <= level)
            found = cKDTree(pos[here]).sparse_distance_matrix(
                cKDTree(pos[below]), radius[here].max(), output_type="ndarray")
            parts_a.append(here[found["i"]])
            parts_b.append(below[found["j"]])
        a, b = np.concatenate(parts_a), np.concatenate(parts_b)
        distinct = a != b
        a, b = a[distinct], b[distinct]
    close = np.einsum("ij,ij->i", pos[a] - pos[b], pos[a] - pos[b]) < (0.5 * (radius[a] + radius[b])) ** 2
    return a[close], b[close]


def _draw(density: DensityField, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """At least ``n`` white-noise points with the density: proposals from its upper bound, thinned."""
    if density.expected_hairs <= 0:
        raise ConstraintError("the hair density is zero everywhere on the mesh: no hair can grow")
    proposal = density.upper * density.area_mm2
    mesh = density.mesh
    tri_parts, bary_parts, have = [], [], 0
    while have < n:
        # Thinning keeps about expected / Σ proposal of them: draw a little more than that.
        draw = int(np.ceil((n - have) * proposal.sum() / density.expected_hairs * 1.05)) + 16
        tri = np.repeat(np.arange(len(proposal)), spread(draw, proposal, rng))
        bary = uniform_barycentric(rng, len(tri))
        pos = np.einsum("ij,ijk->ik", bary, mesh.points[mesh.triangles[tri]])
        accept = rng.random(len(tri)) * density.upper[tri] < density.at(tri, bary, pos)
        tri_parts.append(tri[accept])
        bary_parts.append(bary[accept])
        have += int(accept.sum())
    return np.concatenate(tri_parts), np.concatenate(bary_parts)
