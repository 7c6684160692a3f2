"""Root placement: follicle-like blue noise (and the control experiment's white noise).

Blue noise by dart throwing over a fixed set of candidates: ``CANDIDATES_PER_HAIR`` candidates per
hair are drawn in proportion to the density, stratified over each triangle (one to a cell of a
lattice of small triangles like it: :func:`.sampling.lattice_barycentric`), each gets a random
priority and a conflict radius ``α / √ρ`` from the local target density ``ρ``, and the greedy
maximal set in priority order — which is what sequential dart throwing would keep — is found in
parallel rounds (each round keeps every candidate that precedes all its undecided neighbours). The
conflicting pairs are found on the skin (:mod:`.surface_pairs`: on each triangle's plane, and in
space only near edges and sharp folds), which finds the pairs the search in space finds, but
between sheets of skin pressed together. The set then gets exactly the asked count: the latest
darts go, or the candidates farthest from any root join. Cost is linear in the hair count; memory
is bounded by sampling large coats in blocks.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..errors import ConstraintError
from ..mesh.geometry import corner_blend
from .density import DensityField
from .pairs import close_pairs
from .sampling import allocate, spread, triangle_points
from .surface_pairs import TrianglePlanes, largest_radius, near_edges, pairs_within_triangles

#: Stratified candidates drawn per root. Stratified candidates spread better than white noise for
#: fewer of them (coefficient of variation of the nearest-neighbour distance relative to the local
#: spacing, white noise 0.52; the mouse and a plane of 0.5–500 roots a triangle): 1.25 of them at
#: radius factor 0.45 give 0.223–0.227 with a maximal set 3–5 % over the count, where 1.5 white-noise
#: candidates gave 0.240 (1.2 at 0.43: 0.235, but only 1 % over on the finest plane).
CANDIDATES_PER_HAIR = 1.25
#: Conflict radius in units of the local mean spacing 1/√ρ, chosen so that the maximal set
#: overshoots the wanted count by a few per cent: the trim then removes the latest darts and no
#: filling in (which puts roots closer than the radius) is needed.
RADIUS_FACTOR = 0.45
#: Threads the conflict search uses (results do not depend on it).
SEARCH_THREADS = min(2, os.cpu_count() or 1)
#: Below this many candidates one search is cheaper than starting threads.
_SPLIT_POINTS = 50_000
#: Cube size, in seam margins, of the grid that finds the placed roots next to a block.
_NEAR_CELLS = 4
#: Most cubes of that grid (one byte each).
_MOST_NEAR_CELLS = 1 << 21
#: Roots sampled together; larger coats go block by block (~400 bytes per root of a block, of
#: which ~300 are numpy arrays). Blocks this small keep those arrays in the processor's caches: 2M
#: mouse roots take 1.8 s in blocks of 64k against 3.1 s in blocks of 500k, as evenly spread (the
#: nearest-neighbour spacing's coefficient of variation 0.240 either way; ``benchmarks/RESULTS.md``).
BLOCK_HAIRS = 65_536


def white_noise_roots(density: DensityField, n: int, rng: np.random.Generator
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` independent uniform roots with the given density (the paper's control experiment).

    Returns ``(tri (n,) int64, bary (n, 3) float64)``.
    """
    require_hairs(density, n)
    tri, bary = draw_candidates(density, n, rng)[:2]
    pick = np.sort(rng.permutation(len(tri))[:n])
    return tri[pick], bary[pick]


def blue_noise_roots(density: DensityField, n: int, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` Poisson-disk-like roots with the given density (hairs/mm², relative when n is fixed).

    Conflicts are found on the skin (:mod:`.surface_pairs`): on each triangle's plane, and in space
    only among the candidates near triangle edges. Large coats are sampled in spatially compact
    blocks of about ``BLOCK_HAIRS`` roots (triangles in Morton order), so memory stays bounded; the
    roots already placed near a block's edges take part in its dart throwing as fixed darts, so
    there is no seam between blocks.

    Returns ``(tri (n,) int64, bary (n, 3) float64)``, block by block.
    """
    require_hairs(density, n)
    mesh = density.mesh
    planes = TrianglePlanes.of(mesh)
    expected = density.area_mm2 * density.corner.mean(axis=1)
    blocks = _blocks(mesh, expected, n)
    wanted = allocate(n, [expected[b].sum() for b in blocks])
    work = [(triangles, int(count), block_rng) for triangles, count, block_rng
            in zip(blocks, wanted, rng.spawn(len(blocks))) if count > 0]

    def candidates(block) -> tuple:
        """A block's candidates and their conflicts on the skin: what needs no other block."""
        triangles, count, block_rng = block
        tri, bary, pos, rho = draw_candidates(density, int(np.ceil(CANDIDATES_PER_HAIR * count)),
                                              block_rng, triangles, stratified=True)
        rho *= n / density.expected_hairs                                   # target hairs/mm²
        radius = RADIUS_FACTOR / np.sqrt(np.maximum(rho, 1e-300)) / density.mm_per_unit
        return tri, bary, pos, radius, on_skin(mesh, planes, tri, bary, radius)

    done, root_tri, root_bary, start = [], np.empty(n, dtype=np.int64), np.empty((n, 3)), 0
    # The next two blocks' candidates are drawn while this one's darts are thrown (each block has
    # its own generator, used in the same order either way: the roots do not depend on the threads).
    for (_, count, block_rng), (tri, bary, pos, radius, skin) in zip(work, _ahead(candidates, work)):
        # Only roots near edges can conflict with another triangle's: those of earlier blocks near
        # this block's band are its fixed darts, and this block's own keep them for the next ones.
        fixed_pos, fixed_radius = _near(done, pos[skin.band], 2.0 * radius.max())
        kept = dart_throw(pos, radius, fixed_pos, fixed_radius, count, block_rng, skin,
                          threads=1 if len(work) > 1 else SEARCH_THREADS)
        np.take(tri, kept, out=root_tri[start:start + count])
        np.take(bary, kept, axis=0, out=root_bary[start:start + count])
        start += count
        edge_kept = kept[skin.band[kept]]
        done.append(Placed.of(pos[edge_kept], radius[edge_kept]))
    return root_tri, root_bary


def _ahead(function, items: list):
    """Yield ``function(item)`` for every item in order, the next :data:`SEARCH_THREADS` computed in
    threads meanwhile (with one search thread, or a single item: one after the other): a block's
    candidates cost about twice its darts (the mouse: 27 and 15 ms a block)."""
    if SEARCH_THREADS < 2 or len(items) < 2:
        yield from map(function, items)
        return
    with ThreadPoolExecutor(SEARCH_THREADS) as pool:
        coming = [pool.submit(function, item) for item in items[:SEARCH_THREADS]]
        for item in items[SEARCH_THREADS:]:
            result = coming.pop(0).result()
            coming.append(pool.submit(function, item))
            yield result
        for future in coming:
            yield future.result()


def require_hairs(density: DensityField, n: int) -> None:
    if n > 0 and density.expected_hairs <= 0:
        raise ConstraintError("the hair density is zero everywhere on the mesh: no hair can grow")


def dart_throw(pos, radius, fixed_pos, fixed_radius, n, rng, skin: "SkinPairs | None" = None,
               threads: int = SEARCH_THREADS) -> np.ndarray:
    """Sorted indices of exactly ``n`` candidates (``n`` ≤ their number), blue noise around the fixed.

    Without ``skin`` the conflicts are searched in space; with the candidates' :class:`SkinPairs`
    (:func:`on_skin`) only the band's are, the fixed darts being band points of other triangles.
    The search in space uses up to ``threads`` threads.
    """
    priority = np.concatenate([np.arange(-len(fixed_pos), 0), rng.permutation(len(pos))])
    both_pos, both_radius = np.concatenate([fixed_pos, pos]), np.concatenate([fixed_radius, radius])
    conflicts = (_conflicts(both_pos, both_radius, threads) if skin is None
                 else _skin_conflicts(both_pos, both_radius, len(fixed_pos), skin, threads))
    keep = greedy_disks(both_pos, both_radius, priority, conflicts)[len(fixed_pos):]
    priority = priority[len(fixed_pos):]
    kept = np.flatnonzero(keep)
    if len(kept) > n:
        # The n earliest darts (priorities are distinct, so the set is well defined; sorted below).
        kept = kept[np.argpartition(priority[kept], n - 1)[:n]] if n else kept[:0]
    elif len(kept) < n:
        from scipy.spatial import cKDTree  # rare: the maximal set fell short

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
    # A triangle joins the block in which the middle of its share of the count falls (so one that
    # straddles a boundary goes where most of its hairs are); the clamp only guards the rounding of
    # the very last triangle, whose middle lies just below n.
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


def _near(done: list[Placed], pos: np.ndarray, margin: float):
    """The placed roots near ``pos``: those in a cube of ``_NEAR_CELLS`` × ``margin`` (or more, to
    keep the cubes of the box around ``pos`` below ``_MOST_NEAR_CELLS``) next to one holding a point
    of ``pos``, so that a block meets the shell of placed roots around it rather than everything in
    its bounding box (blocks of a curled-up skin have big, overlapping boxes); blocks whose bounds
    miss the box around ``pos`` are not looked at. Roots beyond the margin that come along change
    nothing: they conflict with none of the block's candidates."""
    if not done or not len(pos):
        return np.zeros((0, 3)), np.zeros(0)
    low, high = np.array([pos[:, k].min() for k in range(3)]), np.array([pos[:, k].max() for k in range(3)])
    # The box spans at most its longest side and two cubes more along each axis.
    size = max(_NEAR_CELLS * margin, float((high - low).max()) / (_MOST_NEAR_CELLS ** (1 / 3) - 3))
    low, high = low - size, high + size
    dims = ((high - low) / size).astype(np.int64) + 1
    # The cubes holding a point of pos and their neighbours, as a (z, y, x) grid of flags: the box
    # is padded by a cube on every side, so the neighbours of a cube lie inside it.
    occupied = np.zeros(dims[::-1], dtype=bool)
    occupied.ravel()[_cell_key(pos, low, size, dims)] = True
    for axis in range(3):
        grid = np.moveaxis(occupied, axis, 0)
        grid[1:] |= grid[:-1]
        grid[:-1] |= grid[1:]
    occupied = occupied.ravel()
    chosen_pos, chosen_radius = [np.zeros((0, 3))], [np.zeros(0)]
    for block in done:
        if np.any(block.low > high) or np.any(block.high < low):
            continue
        placed, radius = block.pos, block.radius
        inside = np.flatnonzero(_in_box(placed, low, high))
        inside = inside[occupied[_cell_key(placed[inside], low, size, dims)]]
        chosen_pos.append(placed[inside])
        chosen_radius.append(radius[inside])
    return np.concatenate(chosen_pos), np.concatenate(chosen_radius)


@dataclass(frozen=True, eq=False)
class Placed:
    """A block's roots near triangle edges (``pos`` (k, 3), ``radius`` (k,)) and their bounds, for
    the blocks after it."""

    pos: np.ndarray
    radius: np.ndarray
    low: np.ndarray
    high: np.ndarray

    @classmethod
    def of(cls, pos: np.ndarray, radius: np.ndarray) -> "Placed":
        low = pos.min(axis=0) if len(pos) else np.full(3, np.inf)
        high = pos.max(axis=0) if len(pos) else np.full(3, -np.inf)
        return cls(pos, radius, low, high)


def _in_box(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    # Column by column: much cheaper than reducing an (m, 3) bool array along its short axis.
    inside = (points[:, 0] >= low[0]) & (points[:, 0] <= high[0])
    for axis in (1, 2):
        inside &= (points[:, axis] >= low[axis]) & (points[:, axis] <= high[axis])
    return inside


def _cell_key(points: np.ndarray, low: np.ndarray, size: float, dims: np.ndarray) -> np.ndarray:
    """(k,) int64 key of the cube of side ``size`` holding each point (points at or above ``low``)."""
    cell = ((points - low) * (1.0 / size)).astype(np.int64)
    return cell[:, 0] + dims[0] * (cell[:, 1] + dims[1] * cell[:, 2])


def greedy_disks(pos: np.ndarray, radius: np.ndarray, priority: np.ndarray,
                 conflicts: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(c,) bool: the candidates sequential dart throwing in ``priority`` order keeps (the pairs
    closer than the mean of their radii: searched in space unless ``conflicts`` gives them)."""
    a, b = _conflicts(pos, radius) if conflicts is None else conflicts
    # Each conflict points from the earlier dart to the later one; a round only needs the conflicts
    # between undecided darts, and few survive the first round, so no adjacency lists are built.
    later = priority[b] < priority[a]
    early, late = np.where(later, b, a), np.where(later, a, b)
    undecided, kept = np.ones(len(pos), dtype=bool), np.zeros(len(pos), dtype=bool)
    while undecided.any():
        # A dart wins when no undecided rival comes before it; the later rivals of winners drop out.
        win = undecided.copy()
        win[late] = False
        kept |= win
        undecided &= ~win
        undecided[late[win[early]]] = False
        live = undecided[early] & undecided[late]
        early, late = early[live], late[live]
    return kept


def _conflicts(pos: np.ndarray, radius: np.ndarray, threads: int = SEARCH_THREADS
               ) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(a, b)`` of candidates closer than the mean of their radii, each pair once (the
    search in space, on up to ``threads`` threads)."""
    if len(pos) < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    octave = np.floor(np.log2(radius / radius.min())).astype(np.int64)
    if octave.max() == 0:
        a, b = _pairs(pos, radius.max(), threads)
    else:
        # Radii spanning octaves: search each octave's pairs with lower octaves at its own radius,
        # so that dense places are not searched at the radius of sparse ones.
        parts_a, parts_b = [], []
        for level in np.unique(octave):
            here, below = np.flatnonzero(octave == level), np.flatnonzero(octave <= level)
            i, j = close_pairs(pos[here], radius[here].max(), pos[below])
            parts_a.append(here[i])
            parts_b.append(below[j])
        a, b = np.concatenate(parts_a), np.concatenate(parts_b)
        distinct = a != b
        a, b = a[distinct], b[distinct]
    return _closer(pos, radius, a, b)


@dataclass(frozen=True, eq=False)
class SkinPairs:
    """Candidates' conflicts found on the skin: their triangles ``tri`` (c,), the ``band`` (c,) bool
    of those that may conflict with another triangle's, and the conflicting pairs ``(i, j)`` on one
    triangle (:mod:`.surface_pairs`)."""

    tri: np.ndarray
    band: np.ndarray
    i: np.ndarray
    j: np.ndarray


def on_skin(mesh, planes: TrianglePlanes, tri, bary, radius) -> SkinPairs:
    """The :class:`SkinPairs` of candidates at ``(tri, bary)`` with conflict radii ``radius``."""
    largest = largest_radius(planes, tri, radius)
    return SkinPairs(tri, near_edges(mesh, planes, tri, bary, largest),
                     *pairs_within_triangles(planes, tri, bary, radius, largest))


def _skin_conflicts(pos, radius, n_fixed, skin: SkinPairs, threads: int):
    """:func:`_conflicts` of ``n_fixed`` fixed darts (band points of other triangles) and then the
    candidates of ``skin``: its pairs on one triangle, and those of the band searched in space."""
    members = np.concatenate([np.arange(n_fixed), n_fixed + np.flatnonzero(skin.band)])
    side = np.concatenate([np.full(n_fixed, -1), skin.tri[skin.band]])
    a, b = _conflicts(pos[members], radius[members], threads)
    # Pairs on one triangle are the plane search's; pairs between fixed darts stay, as they were.
    across = (side[a] != side[b]) | (side[a] < 0)
    return (np.concatenate([members[a[across]], n_fixed + skin.i]),
            np.concatenate([members[b[across]], n_fixed + skin.j]))


def _closer(pos, radius, a, b):
    """The pairs ``(a, b)`` closer than the mean of their radii."""
    gap = pos[a] - pos[b]
    close = np.einsum("ij,ij->i", gap, gap) < (0.5 * (radius[a] + radius[b])) ** 2
    return a[close], b[close]


def _pairs(pos: np.ndarray, r: float, threads: int) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(a, b)`` of points closer than ``r`` scene units, each once.

    The points are cut into ``threads`` slabs along their longest extent, each grown by
    ``r`` so that it holds every pair whose lower end lies in it, and the slabs are searched at
    once (numpy releases the GIL on the large array operations). The pairs are a set: the same
    whatever the number of slabs.
    """
    slabs = threads if len(pos) >= _SPLIT_POINTS else 1
    if slabs == 1:
        return close_pairs(pos, r)
    x = pos[:, int(np.argmax(np.ptp(pos, axis=0)))]
    cuts = np.concatenate([[-np.inf], np.quantile(x, np.arange(1, slabs) / slabs), [np.inf]])

    def search(i: int) -> tuple[np.ndarray, np.ndarray]:
        members = np.flatnonzero((x >= cuts[i] - r) & (x < cuts[i + 1] + r))
        a, b = (members[k] for k in close_pairs(pos[members], r))
        low = np.minimum(x[a], x[b])
        inside = (low >= cuts[i]) & (low < cuts[i + 1])
        return a[inside], b[inside]

    with ThreadPoolExecutor(slabs) as pool:
        found = list(pool.map(search, range(slabs)))
    return np.concatenate([f[0] for f in found]), np.concatenate([f[1] for f in found])


def draw_candidates(density: DensityField, n: int, rng: np.random.Generator,
                    triangles: np.ndarray | None = None, stratified: bool = False
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """At least ``n`` points with the density (on ``triangles`` only, if given): proposals from its
    upper bound, thinned to it. The proposals are white noise, or ``stratified`` over each triangle
    (:func:`.sampling.lattice_barycentric`).

    Returns ``(tri (k,) int64, bary (k, 3), positions (k, 3) scene units, density (k,) hairs/mm²)``.
    """
    triangles = np.arange(len(density.upper)) if triangles is None else triangles
    proposal = density.upper[triangles] * density.area_mm2[triangles]
    expected = density.expected_on(triangles)
    mesh = density.mesh
    if density.uniform_per_triangle:
        # The density is its upper bound on every triangle: proposals are the points, none is thinned.
        local, bary = triangle_points(rng, spread(n, proposal, rng), stratified)
        tri = triangles[local]
        return tri, bary, corner_blend(mesh, "points", np.take(mesh.triangles, tri, axis=0), bary), density.upper[tri]
    parts, have = [], 0
    while have < n:
        # Thinning keeps about expected / Σ proposal of them: draw a little more than that.
        draw = int(np.ceil((n - have) * proposal.sum() / expected * 1.05)) + 16
        local, bary = triangle_points(rng, spread(draw, proposal, rng), stratified)
        tri = triangles[local]
        pos = corner_blend(mesh, "points", np.take(mesh.triangles, tri, axis=0), bary)
        value = density.at(tri, bary, pos)
        accept = rng.random(len(tri)) * density.upper[tri] < value
        parts.append((tri[accept], bary[accept], pos[accept], value[accept]))
        have += int(accept.sum())
    return tuple(np.concatenate(arrays) for arrays in zip(*parts))
