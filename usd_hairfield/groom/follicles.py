"""Follicle patterning (``hairfield:rootPattern = "follicles"``, SPEC §14): roots in developmental waves.

The model
---------
Hair follicles are spaced by an activator–inhibitor reaction–diffusion system: WNT activates its
own expression and that of its inhibitor DKK, and DKK, diffusing faster, suppresses WNT around
every placode [SRTS06]. We simulate the same class of system, the Gierer–Meinhardt activator–
inhibitor with activator saturation [GM72, M82], on a periodic square patch (a torus, so the patch
tiles without seams), as Turk simulated reaction–diffusion for textures [T91]::

    ∂a/∂t = D_a ∇²a + a² / (h (1 + κ a²)) − a + σ        (a: activator, WNT)
    ∂h/∂t = D_h ∇²h + μ (a² − h)                          (h: inhibitor, DKK)

with the parameters of :func:`simulate_patch` (ours, chosen to give a spot pattern; not the values
of [SRTS06]'s supplement). Its spots are regular: their nearest-neighbour distances have a
coefficient of variation of 0.07 and none is closer than ``RD_NN_MIN`` = 0.83 mean spacings
(1/√ρ). That is the law the skin uses: a placode inhibits new ones within a range set by the
inhibitor, and the spacing scales with the density.

On the skin, the patch is not pasted (the mouse's 1,688 triangles are coarser than its guard-hair
spacing, so every triangle border would be a seam, and the spacing must follow the local density):
each wave places its follicles by lateral inhibition with the patch's spacing law — a maximal set of
candidates (in proportion to the density) none of which lies within ``INHIBITION`` local spacings
of another of its wave, nor within ``CROSS_INHIBITION`` spacings of an earlier follicle.

The waves
---------
Primary follicles form first (guard hairs, E14 in the mouse), secondary ones between them (awl and
auchene, E16–17), tertiary ones last (zigzag, E18 to birth) [C66, S07]; earlier follicles are the
larger ones [S07]. So the types go in order of their mean diameter, largest first (whiskers, then
guard, then auchene and awl, zigzag; see :func:`wave_order`); each is its own wave, evenly spread by itself and kept away from the
follicles already there. Counts are exact: a region-restricted type takes its fraction of the hairs
its regions are expected to hold, the other types share the rest by their fractions.

Sources
-------
[SRTS06] S. Sick, S. Reinker, J. Timmer, T. Schlake, "WNT and DKK determine hair follicle spacing
         through a reaction-diffusion mechanism", Science 314(5804):1447–1450, 2006, and its
         supporting online material.
[GM72]   A. Gierer, H. Meinhardt, "A theory of biological pattern formation", Kybernetik 12:30–39, 1972.
[M82]    H. Meinhardt, Models of Biological Pattern Formation, Academic Press, 1982.
[T91]    G. Turk, "Generating textures on arbitrary surfaces using reaction-diffusion", SIGGRAPH '91,
         Computer Graphics 25(4):289–298, 1991.
[C66]    J. H. Claxton, "The hair follicle group in mice", Anat. Rec. 154(2):195–207, 1966.
[S07]    T. Schlake, "Determination of hair structure and shape", Semin. Cell Dev. Biol.
         18(2):267–273, 2007.
"""

from __future__ import annotations

import numpy as np

from .density import DensityField
from .presets import HairType
from .roots import draw_candidates, greedy_disks, require_hairs
from .sampling import allocate

#: Nearest-neighbour distance of the patch's spots in mean spacings (1/√ρ): the smallest and the
#: mean, measured by :func:`patch_spacing` on :func:`simulate_patch` (a test keeps them in step).
RD_NN_MIN = 0.83
RD_NN_MEAN = 0.94
#: Inhibition range within a wave, in the wave's own mean spacings: the patch's closest spots at
#: 0.83, less what a random sequential placement can fill on a surface (0.83 jams).
INHIBITION = 0.72
#: The same for a dense wave (one with more than ``SPARSE_SHARE`` of the hairs), which must also
#: fit between the follicles already there.
INHIBITION_DENSE = 0.5
#: Range in which an earlier follicle inhibits a new one, in mean spacings of all follicles so far.
CROSS_INHIBITION = 0.5
#: Candidates per follicle of a wave: sparse waves are cheap, so they get more (a more regular set).
CANDIDATES_SPARSE = 8.0
CANDIDATES_DENSE = 2.5
#: A wave with at most this share of the hairs counts as sparse.
SPARSE_SHARE = 0.1


def wave_order(types: tuple[HairType, ...]) -> np.ndarray:
    """Type indices in the order their follicles form: largest mean diameter first [S07], the rare
    types (at most ``SPARSE_SHARE`` of the hairs) before the common ones, so that a rare type is
    laid out evenly before the gaps fill (auchene before awl, both of the secondary wave)."""
    return np.lexsort((-np.array([t.diameter_mean for t in types]),
                       np.array([t.fraction > SPARSE_SHARE for t in types])))


def wave_counts(density: DensityField, types: tuple[HairType, ...], n: int,
                region_names: tuple[str, ...]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Exact follicles per type and the triangles each may use.

    A restricted type takes its fraction of the hairs expected in its regions (density × area);
    the unrestricted types share the rest by their fractions (largest remainder).
    """
    expected = density.area_mm2 * density.corner.mean(axis=1)
    total = max(float(expected.sum()), 1e-300)
    everywhere = np.flatnonzero(expected > 0)
    lowered = [name.lower() for name in region_names]
    counts = np.zeros(len(types), dtype=np.int64)
    domains = []
    for index, t in enumerate(types):
        if not t.regions:
            domains.append(everywhere)
            continue
        allowed = [r for r, name in enumerate(lowered) if any(part in name for part in t.regions)]
        domain = np.flatnonzero(np.isin(density.tri_region, allowed) & (expected > 0))
        counts[index] = int(round(t.fraction * n * expected[domain].sum() / total))
        domains.append(domain)
    free = np.array([0.0 if t.regions else t.fraction for t in types])
    counts += allocate(n - int(counts.sum()), free)
    return counts, domains


def follicle_roots(density: DensityField, types: tuple[HairType, ...], n: int,
                   region_names: tuple[str, ...], rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` follicles in waves, with their types.

    Returns ``(tri (n,) int64, bary (n, 3) float64, type_id (n,) int32)``, wave by wave.
    """
    require_hairs(density, n)
    counts, domains = wave_counts(density, types, n, region_names)
    expected = density.area_mm2 * density.corner.mean(axis=1)
    scale = n / max(float(expected.sum()), 1e-300)          # relative density → hairs/mm²
    placed_pos, parts, so_far = np.zeros((0, 3)), [], 0
    for index, wave_rng in zip(wave_order(types), rng.spawn(len(types))):
        count = int(counts[index])
        if count == 0:
            continue
        domain = domains[index]
        share = count / max(float(expected[domain].sum()) * scale, 1e-300)
        per = CANDIDATES_SPARSE if count <= SPARSE_SHARE * n else CANDIDATES_DENSE
        tri, bary, pos, rho = draw_candidates(density, int(np.ceil(per * count)), wave_rng, domain)
        rho = np.maximum(rho * scale, 1e-300)                  # all hairs, hairs/mm²
        inhibition = INHIBITION if count <= SPARSE_SHARE * n else INHIBITION_DENSE
        radius = inhibition / np.sqrt(share * rho) / density.mm_per_unit
        so_far += count
        cross = CROSS_INHIBITION / np.sqrt(so_far / n * rho) / density.mm_per_unit
        kept = _wave(pos, radius, cross, placed_pos, count, wave_rng)
        parts.append((tri[kept], bary[kept], np.full(count, index, dtype=np.int32)))
        placed_pos = np.concatenate([placed_pos, pos[kept]])
    if not parts:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0, dtype=np.int32)
    return tuple(np.concatenate(arrays) for arrays in zip(*parts))


def _wave(pos, radius, cross, placed, n, rng) -> np.ndarray:
    """Indices of ``n`` candidates: a maximal set by ``radius`` in random order, those inhibited by
    an earlier follicle (closer than ``cross``) taken last, trimmed or filled to exactly ``n``."""
    from scipy.spatial import cKDTree

    free = np.ones(len(pos), dtype=bool)
    if len(placed):
        free = cKDTree(placed).query(pos, distance_upper_bound=cross.max())[0] >= cross
    candidates = np.flatnonzero(free)
    priority = rng.permutation(len(candidates))
    keep = greedy_disks(pos[candidates], radius[candidates], priority)
    kept = candidates[keep]
    if len(kept) >= n:
        return np.sort(kept[np.argpartition(priority[keep], n - 1)[:n]])
    # Short (the earlier waves left little room): the candidates in the widest gaps join, at half
    # the ranges, so that no two of them share a gap.
    rest = np.setdiff1d(np.arange(len(pos)), kept)
    gap = cKDTree(np.concatenate([placed, pos[kept]])).query(pos[rest])[0] / radius[rest]
    rest = rest[np.argsort(-gap, kind="stable")]
    both = np.concatenate([kept, rest])
    keep = greedy_disks(pos[both], 0.5 * radius[both], np.arange(len(both)))
    extra = both[len(kept):][keep[len(kept):]][:n - len(kept)]
    if len(extra) < n - len(kept):
        extra = np.concatenate([extra, np.setdiff1d(rest, extra)[:n - len(kept) - len(extra)]])
    return np.sort(np.concatenate([kept, extra]))


def simulate_patch(size: int = 96, steps: int = 1500, dt: float = 0.2, seed: int = 0,
                   d_activator: float = 0.5, d_inhibitor: float = 20.0, saturation: float = 0.05,
                   inhibitor_rate: float = 1.2, basal: float = 0.01) -> np.ndarray:
    """The activator ``a`` (size, size) of the model above on a periodic grid (unit cell spacing).

    Semi-implicit: the reactions explicit, the diffusion implicit in Fourier space (the five-point
    Laplacian's symbol), so the patch is a torus and tiles without seams.
    """
    rng = np.random.default_rng(seed)
    k = 2.0 * np.pi * np.fft.fftfreq(size)
    laplacian = -(4.0 - 2.0 * np.cos(k)[:, None] - 2.0 * np.cos(k)[None, :])
    solve_a = 1.0 / (1.0 - dt * d_activator * laplacian)
    solve_h = 1.0 / (1.0 - dt * d_inhibitor * laplacian)
    a = 1.0 + 0.01 * rng.standard_normal((size, size))
    h = np.ones((size, size))
    for _ in range(steps):
        react_a = a * a / (h * (1.0 + saturation * a * a)) - a + basal
        react_h = inhibitor_rate * (a * a - h)
        a = np.fft.ifft2(np.fft.fft2(a + dt * react_a) * solve_a).real
        h = np.fft.ifft2(np.fft.fft2(h + dt * react_h) * solve_h).real
    return a


def patch_spots(a: np.ndarray) -> np.ndarray:
    """(k, 2) grid positions of the spots of a periodic patch: strict local maxima above mid-height."""
    neighbours = [np.roll(a, (i, j), axis=(0, 1)) for i in (-1, 0, 1) for j in (-1, 0, 1) if i or j]
    peak = (a > np.max(neighbours, axis=0)) & (a > 0.5 * (a.max() + a.mean()))
    return np.argwhere(peak).astype(np.float64)


def patch_spacing(a: np.ndarray) -> tuple[float, float, float]:
    """Nearest-neighbour distance of the spots (periodic): (smallest, mean) in mean spacings, and
    the coefficient of variation."""
    from scipy.spatial import cKDTree

    spots = patch_spots(a)
    d = cKDTree(spots, boxsize=a.shape[0]).query(spots, k=2)[0][:, 1]
    spacing = a.shape[0] / np.sqrt(len(spots))
    return float(d.min() / spacing), float(d.mean() / spacing), float(d.std() / d.mean())
