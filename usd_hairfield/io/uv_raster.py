"""Conservative rasterisation of a mesh's UV triangles into texels, with barycentrics at texel centres.

Texel units: texel ``(i, j)`` spans ``[i, i + 1) × [j, j + 1)`` of ``st · res``, its centre at ``+ 0.5``;
rows count from the bottom (``v`` up). Where triangles overlap, a texel whose centre lies inside a
triangle beats one the triangle merely touches, and among equals the lowest triangle index wins.
"""

from __future__ import annotations

import numpy as np

from ..mesh.geometry import triangle_areas, valid_triangles
from ..mesh.topology import TriMesh
from ..ragged import ragged_arange

#: Candidate texels (bounding-box texels of the triangles) tested at once; bounds the rasteriser's
#: memory to a few hundred MB however large the map.
RASTER_CHUNK = 1 << 21
#: Triangles whose UV area is below this fraction of a texel's area cannot be rasterised on their own
#: (their barycentrics are ill-conditioned); their neighbours and the dilation cover them.
MIN_UV_AREA_TEXELS = 1e-8


def texel_triangles(mesh: TriMesh, st: np.ndarray, res: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The triangles' UVs in texel units and the winning triangle of every texel they touch.

    Parameters
    ----------
    mesh : TriMesh.
    st : (m, 3, 2) float64, the UV of every triangle corner.
    res : the map's width and height in texels.

    Returns
    -------
    uv : (m, 3, 2) float64 corners in texel units (non-finite UVs zeroed; their triangles are unused).
    triangle, texel : (k,) int64, ``texel = row_from_bottom · res + column``.
    """
    finite = np.isfinite(st).all(axis=(1, 2))
    uv = np.where(finite[:, None, None], st, 0.0) * res
    edge_1, edge_2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    double_area = edge_1[:, 0] * edge_2[:, 1] - edge_1[:, 1] * edge_2[:, 0]
    usable = (valid_triangles(mesh, triangle_areas(mesh)) & finite
              & (np.abs(double_area) > 2 * MIN_UV_AREA_TEXELS))
    triangle, texel = _rasterise(uv, usable, res)
    return uv, triangle, texel


def _rasterise(uv: np.ndarray, usable: np.ndarray, res: int) -> tuple[np.ndarray, np.ndarray]:
    """The winning triangle of every texel the usable triangles touch.

    Parameters
    ----------
    uv : (m, 3, 2) float array, the triangles' corners in texel units (``st · res``).
    usable : (m,) bool, the triangles to draw.
    res : the map's width and height in texels.

    Returns
    -------
    triangle, texel : (k,) int64 arrays, ``texel = row_from_bottom · res + column``.
    """
    m = len(uv)
    low = np.clip(np.floor(uv.min(axis=1)), 0, res).astype(np.int64)
    high = np.clip(np.ceil(uv.max(axis=1)), 0, res).astype(np.int64)
    height = high[:, 1] - low[:, 1]
    box = np.where(usable, (high[:, 0] - low[:, 0]) * height, 0)
    tris = np.flatnonzero(box)
    # Per texel the best key: (0 if its centre is inside, else 1) · m + triangle — the smallest wins.
    no_winner = np.int64(2 * m)
    best = np.full(res * res, no_winner, dtype=np.int64)
    if len(tris):
        # Chunks by bounding-box texels, an upper bound of the texels a chunk draws.
        ends = np.cumsum(box[tris])
        bounds = np.searchsorted(ends, np.arange(RASTER_CHUNK, ends[-1], RASTER_CHUNK), side="right")
        for chunk in np.split(tris, np.unique(bounds)):
            t, row = _expand(chunk, low[chunk, 1], height[chunk])
            # A texel square overlaps the triangle exactly where its column range meets the x range of
            # the triangle's part inside the texel row (a convex piece): conservative coverage.
            left, right = _x_range(uv[t], row, row + 1.0)
            left = np.clip(np.floor(left), 0, res).astype(np.int64)
            right = np.clip(np.ceil(right), 0, res).astype(np.int64)
            centre_left, centre_right = _x_range(uv[t], row + 0.5, row + 0.5)
            span, column = _expand(np.arange(len(t)), left, np.maximum(right - left, 0))
            inside = (column + 0.5 >= centre_left[span]) & (column + 0.5 <= centre_right[span])
            np.minimum.at(best, row[span] * res + column, np.where(inside, 0, m) + t[span])
    texel = np.flatnonzero(best < no_winner)
    return best[texel] % m, texel


def _expand(owner: np.ndarray, first: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``owner[i]`` repeated ``count[i]`` times, with the integers ``first[i] … first[i] + count[i] − 1``."""
    run, offset = ragged_arange(count)
    return owner[run], first[run] + offset


def _x_range(uv: np.ndarray, y_low: np.ndarray, y_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k,) min and max x of triangles ``uv`` (k, 3, 2) within the bands ``y_low ≤ y ≤ y_high``.

    The extremes of a convex piece are among the corners inside the band and the points where the
    edges cross its two lines; an empty piece gives ``(+inf, -inf)``.
    """
    x, y = uv[..., 0], uv[..., 1]
    x_next, y_next = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    xs, valid = [x], [(y >= y_low[:, None]) & (y <= y_high[:, None])]
    with np.errstate(divide="ignore", invalid="ignore"):
        for line in (y_low[:, None], y_high[:, None]):
            along = (line - y) / (y_next - y)       # NaN or inf on edges parallel to the line
            xs.append(x + along * (x_next - x))
            valid.append((along >= 0.0) & (along <= 1.0))
    xs, valid = np.concatenate(xs, axis=1), np.concatenate(valid, axis=1)
    return np.where(valid, xs, np.inf).min(axis=1), np.where(valid, xs, -np.inf).max(axis=1)


def texel_barycentrics(uv: np.ndarray, triangle: np.ndarray, texel: np.ndarray, res: int) -> np.ndarray:
    """(k, 3) barycentrics of texel centres in their triangles (either winding), clamped into them.

    A texel its triangle touches but does not contain takes the triangle's point nearest in
    barycentric terms, so that the field is never extrapolated.
    """
    corners = uv[triangle]
    point = np.stack([texel % res + 0.5, texel // res + 0.5], axis=1)
    edge_1, edge_2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    offset = point - corners[:, 0]
    double_area = edge_1[:, 0] * edge_2[:, 1] - edge_1[:, 1] * edge_2[:, 0]
    beta_1 = (offset[:, 0] * edge_2[:, 1] - offset[:, 1] * edge_2[:, 0]) / double_area
    beta_2 = (edge_1[:, 0] * offset[:, 1] - edge_1[:, 1] * offset[:, 0]) / double_area
    bary = np.clip(np.stack([1.0 - beta_1 - beta_2, beta_1, beta_2], axis=1), 0.0, None)
    return bary / bary.sum(axis=1, keepdims=True)
