"""The viewport proxy (SPEC §13): an evenly spread subset of a coat's hairs, chosen from its plan.

The proxy's hairs are chosen before any hair grows, the way the roots themselves were: a seeded,
evenly spaced pick of ``CANDIDATES_PER_PROXY_HAIR`` candidates per proxy hair in the order of the
planned roots (which come triangle by triangle, so the pick is spread over the skin and follows the
density), thinned by dart throwing with the spacing of the proxy's own density (``proxy_hairs /
hairs`` of the coat's) to exactly the asked number. The proxy's hairs are then
taken from each chunk of the coat as it is grown (:class:`ProxyGatherer`: the same points, never
grown twice), so a 2-million-hair coat's proxy never needs the coat in memory; only its widths are
scaled, by
``hairs / proxy hairs``, so that the proxy covers the skin about as much as the coat (a hair covers
about its length × its width).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..mesh.geometry import corner_blend
from .density import DensityField
from .roots import dart_throw, on_skin
from .surface_pairs import TrianglePlanes

#: Candidates per proxy hair and their conflict radius in proxy spacings. Measured on a sphere
#: (6,000 roots, a proxy of 600; 20 seeds): an evenly spaced pick at 1.5 and 0.5 keeps 8–10 % more
#: than asked, with a nearest-neighbour coefficient of variation of 0.20 and every root within 1.78
#: proxy spacings of a proxy hair on average (above 2 for 1 seed in 20); a random pick of as many
#: at 0.45 gave 0.24 and 2.07 (above 2 for 15 seeds in 20).
CANDIDATES_PER_PROXY_HAIR = 1.5
PROXY_RADIUS_FACTOR = 0.5


def proxy_subset(density: DensityField, root_triangle: np.ndarray, root_barycentric: np.ndarray,
                 wanted: int, rng: np.random.Generator) -> np.ndarray:
    """Sorted (k,) int64 indices of an evenly spread subset of the roots, ``k = min(wanted, roots)``.

    Parameters
    ----------
    density : the coat's density field (hairs/mm², relative when the count is fixed).
    root_triangle, root_barycentric : (h,) and (h, 3), the planned roots.
    wanted : hairs in the proxy.
    rng : seeds the pick.
    """
    n = len(root_triangle)
    if wanted >= n:
        return np.arange(n, dtype=np.int64)
    if wanted <= 0:
        return np.zeros(0, dtype=np.int64)
    picked = min(n, int(np.ceil(CANDIDATES_PER_PROXY_HAIR * wanted)))
    candidates = np.floor((np.arange(picked) + rng.random()) * (n / picked)).astype(np.int64)
    tri, bary = root_triangle[candidates], root_barycentric[candidates]
    mesh = density.mesh
    pos = corner_blend(mesh, "points", np.take(mesh.triangles, tri, axis=0), bary)
    rho = density.at(tri, bary, pos) * (wanted / density.expected_hairs)   # proxy hairs/mm²
    radius = PROXY_RADIUS_FACTOR / np.sqrt(np.maximum(rho, 1e-300)) / density.mm_per_unit
    kept = dart_throw(pos, radius, np.zeros((0, 3)), np.zeros(0), wanted, rng,
                      on_skin(mesh, TrianglePlanes.of(mesh), tri, bary, radius))
    return candidates[kept].astype(np.int64)


def proxy_coat(coat, n_hairs: int):
    """The grown proxy hairs ``coat`` of a coat of ``n_hairs``, widths scaled to cover as much skin."""
    scale = n_hairs / max(coat.n_hairs, 1)
    return replace(coat, widths=(coat.widths * np.float32(scale)).astype(np.float32))


class ProxyGatherer:
    """Collects the proxy's hairs from the coat's chunks as they are grown, in the coat's order.

    ``take(coat, start)`` after each chunk ``[start, start + coat.n_hairs)``; ``proxy()`` once all
    are taken: the proxy coat, widths scaled (:func:`proxy_coat`), None when the plan has none.
    """

    def __init__(self, proxy_index: np.ndarray | None, n_hairs: int):
        self.index, self.n_hairs, self.pieces = proxy_index, n_hairs, []

    def take(self, coat, start: int) -> None:
        if self.index is None:
            return
        low, high = np.searchsorted(self.index, [start, start + coat.n_hairs])
        if high - low == coat.n_hairs:      # a coat no larger than its proxy is its own proxy
            self.pieces.append(coat)
        elif high > low:
            self.pieces.append(coat.select(self.index[low:high] - start))

    def proxy(self):
        if self.index is None or not self.pieces:
            return None
        return proxy_coat(type(self.pieces[0]).join(self.pieces), self.n_hairs)
