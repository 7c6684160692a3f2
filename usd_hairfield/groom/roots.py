"""Root placement: follicle-like blue noise (and the control experiment's white noise).

Blue noise by dart throwing over a fixed set of candidates: ``CANDIDATES_PER_HAIR`` white-noise
candidates per hair are drawn in proportion to the density, each gets a random priority and a
conflict radius ``α / √ρ`` from the local target density ``ρ``, and the greedy maximal set in
priority order — which is what sequential dart throwing would keep — is found in parallel rounds
(each round keeps every candidate that precedes all its undecided neighbours). The set then gets
exactly the asked count: the latest darts go, or the candidates farthest from any root join. Cost
is linear in the hair count; memory is bounded by sampling large coats in blocks.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.spatial import cKDTree

from ..errors import ConstraintError
from .density import DensityField
from .sampling import allocate, spread, uniform_barycentric

#: White-noise candidates drawn per root. Measured on a plane (coefficient of variation of the
#: nearest-neighbour distance; white noise gives 0.52): 2 → 0.18, 3 → 0.15 at 2× the cost.
CANDIDATES_PER_HAIR = 2
#: Conflict radius in units of the local mean spacing 1/√ρ, chosen so that the maximal set
#: overshoots the wanted count by ~5–10 %: the trim then removes the latest darts and no filling in
#: (which puts roots closer than the radius) is needed.
RADIUS_FACTOR = 0.53
#: Roots sampled together; larger coats go block by block (memory ~400 bytes per root of a block).
BLOCK_HAIRS = 500_000


def white_noise_roots(density: DensityField, n: int, rng: np.random.Generator
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` independent uniform roots with the given density (the paper's control experiment).

    Returns ``(tri (n,) int64, bary (n, 3) float64)``.
    """
    _require_hairs(density, n)
    tri, bary = _draw(density, n, rng)
    pick = np.sort(rng.permutation(len(tri))[:n])
    return tri[pick], bary[pick]


def blue_noise_roots(density: DensityField, n: int, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` Poisson-disk-like roots with the given density (hairs/mm², relative when n is fixed).

    Large coats are sampled in spatially compact blocks of about ``BLOCK_HAIRS`` roots (triangles
    in Morton order), so memory stays bounded; the roots already placed near a block take part in
    its dart throwing as fixed darts, so there is no seam between blocks.

    Returns ``(tri (n,) int64, bary (n, 3) float64)``, block by block.
    """
    _require_hairs(density, n)
    mesh = density.mesh
    expected = density.area_mm2 * density.corner.mean(axis=1)
    blocks = _blocks(mesh, expected, n)
    wanted = allocate(n, [expected[b].sum() for b in blocks])
    done_pos, done_radius, parts = [], [], []
    for triangles, count, block_rng in zip(blocks, wanted, rng.spawn(len(blocks))):
        if count == 0:
            continue
        tri, bary = _draw(density, CANDIDATES_PER_HAIR * int(count), block_rng, triangles)
        pos = np.einsum("ij,ijk->ik", bary, mesh.points[mesh.triangles[tri]])
        rho = n * density.at(tri, bary, pos) / density.expected_hairs        # target hairs/mm²
        radius = RADIUS_FACTOR / np.sqrt(np.maximum(rho, 1e-300)) / density.mm_per_unit
        fixed_pos, fixed_radius = _near(done_pos, done_radius, pos, 2.0 * radius.max())
        kept = _dart_throw(pos, radius, fixed_pos, fixed_radius, int(count), block_rng)
        parts.append((tri[kept], bary[kept]))
        done_pos.append(pos[kept])
        done_radius.append(radius[kept])
    if not parts:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _require_hairs(density: DensityField, n: int) -> None:
    if n > 0 and density.expected_hairs <= 0:
        raise ConstraintError("the hair density is zero everywhere on the mesh: no hair can grow")


def _dart_throw(pos, radius, fixed_pos, fixed_radius, n, rng) -> np.ndarray:
    """Sorted indices of exactly ``n`` candidates (``n`` ≤ their number), blue noise around the fixed."""
    priority = np.concatenate([np.arange(-len(fixed_pos), 0), rng.permutation(len(pos))])
    keep = _greedy_disks(np.concatenate([fixed_pos, pos]), np.concatenate([fixed_radius, radius]),
                         priority)[len(fixed_pos):]
    priority = priority[len(fixed_pos):]
    kept = np.flatnonzero(keep)
    if len(kept) > n:
        kept = kept[np.argsort(priority[kept], kind="stable")[:n]]
    elif len(kept) < n:
        rest = np.flatnonzero(~keep)
        gap = cKDTree(np.concatenate([fixed_pos, pos[kept]])).query(pos[rest])[0] / radius[rest]
        kept = np.concatenate([kept, rest[np.argsort(-gap, kind="stable")[:n - len(kept)]]])
    return np.sort(kept)


def _blocks(mesh, expected: np.ndarray, n: int) -> list[np.ndarray]:
    """Triangle index arrays of spatially compact blocks of about ``BLOCK_HAIRS`` expected roots."""
    used = np.flatnonzero(expected > 0)
    if n <= BLOCK_HAIRS or len(used) < 2:
        return [used]
    centre = mesh.points[mesh.triangles[used]].mean(axis=1)
    low, high = centre.min(axis=0), centre.max(axis=0)
    cell = ((centre - low) / np.maximum(high - low, 1e-300).max() * 1023).astype(np.uint64)
    order = used[np.argsort(_morton(cell), kind="stable")]
    share = np.cumsum(expected[order]) / expected[order].sum() * n
    block = np.minimum((share - 0.5 * expected[order] / expected[order].sum() * n) // BLOCK_HAIRS,
                       n // BLOCK_HAIRS).astype(np.int64)
    cuts = np.flatnonzero(np.diff(block)) + 1
    return np.split(order, cuts)


def _morton(cell: np.ndarray) -> np.ndarray:
    """Morton (Z-order) codes of (m, 3) integer cells below 1024."""
    code = np.zeros(len(cell), dtype=np.uint64)
    for axis in range(3):
        x = cell[:, axis].copy()
        for shift, mask in ((16, 0x030000FF), (8, 0x0300F00F), (4, 0x030C30C3), (2, 0x09249249)):
            x = (x | (x << np.uint64(shift))) & np.uint64(mask)
        code |= x << np.uint64(axis)
    return code


def _near(done_pos: list, done_radius: list, pos: np.ndarray, margin: float):
    """The placed roots within ``margin`` of the bounding box of ``pos``."""
    if not done_pos:
        return np.zeros((0, 3)), np.zeros(0)
    low, high = pos.min(axis=0) - margin, pos.max(axis=0) + margin
    chosen_pos, chosen_radius = [], []
    for placed, radius in zip(done_pos, done_radius):
        inside = np.all((placed >= low) & (placed <= high), axis=1)
        chosen_pos.append(placed[inside])
        chosen_radius.append(radius[inside])
    return np.concatenate(chosen_pos), np.concatenate(chosen_radius)


def _greedy_disks(pos: np.ndarray, radius: np.ndarray, priority: np.ndarray) -> np.ndarray:
    """(c,) bool: the candidates sequential dart throwing in ``priority`` order keeps."""
    c = len(pos)
    a, b = _conflicts(pos, radius)
    # Row-sorted symmetric conflict lists (CSR's counting sort is much cheaper than an argsort).
    rows, cols = np.concatenate([a, b]), np.concatenate([b, a])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(c, c)).tocsr()
    b = graph.indices
    a = np.repeat(np.arange(c), np.diff(graph.indptr))
    has = np.diff(graph.indptr) > 0
    starts = graph.indptr[:-1][has]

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
        a, b = _tree(pos).query_pairs(radius.max(), output_type="ndarray").T
    else:
        # Radii spanning octaves: search each octave's pairs with lower octaves at its own radius,
        # so that dense places are not searched at the radius of sparse ones.
        parts_a, parts_b = [], []
        for level in np.unique(octave):
            here, below = np.flatnonzero(octave == level), np.flatnonzero(octave <= level)
            found = _tree(pos[here]).sparse_distance_matrix(
                _tree(pos[below]), radius[here].max(), output_type="ndarray")
            parts_a.append(here[found["i"]])
            parts_b.append(below[found["j"]])
        a, b = np.concatenate(parts_a), np.concatenate(parts_b)
        distinct = a != b
        a, b = a[distinct], b[distinct]
    close = np.einsum("ij,ij->i", pos[a] - pos[b], pos[a] - pos[b]) < (0.5 * (radius[a] + radius[b])) ** 2
    return a[close], b[close]


def _tree(points: np.ndarray) -> cKDTree:
    # An unbalanced tree builds twice as fast and answers these small-radius queries as fast.
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


def _draw(density: DensityField, n: int, rng: np.random.Generator, triangles: np.ndarray | None = None
          ) -> tuple[np.ndarray, np.ndarray]:
    """At least ``n`` white-noise points with the density (on ``triangles`` only, if given):
    proposals from its upper bound, thinned to it."""
    triangles = np.arange(len(density.upper)) if triangles is None else triangles
    proposal = density.upper[triangles] * density.area_mm2[triangles]
    expected = density.area_mm2[triangles] @ density.corner[triangles].mean(axis=1)
    mesh = density.mesh
    tri_parts, bary_parts, have = [], [], 0
    while have < n:
        # Thinning keeps about expected / Σ proposal of them: draw a little more than that.
        draw = int(np.ceil((n - have) * proposal.sum() / expected * 1.05)) + 16
        tri = np.repeat(triangles, spread(draw, proposal, rng))
        bary = uniform_barycentric(rng, len(tri))
        pos = np.einsum("ij,ijk->ik", bary, mesh.points[mesh.triangles[tri]])
        accept = rng.random(len(tri)) * density.upper[tri] < density.at(tri, bary, pos)
        tri_parts.append(tri[accept])
        bary_parts.append(bary[accept])
        have += int(accept.sum())
    return np.concatenate(tri_parts), np.concatenate(bary_parts)
