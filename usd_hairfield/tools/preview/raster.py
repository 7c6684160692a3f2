"""The preview's rasterisers: z-buffered triangles and one-pixel polylines, screen space → pixel hits.

Both work on every primitive at once, in chunks of about ``_SAMPLE_CHUNK`` candidate pixels or line
samples so that the memory stays bounded on a full coat.
"""

from __future__ import annotations

import numpy as np

from ...ragged import ragged_arange

_SAMPLE_CHUNK = 4_000_000  # pixel candidates or hair samples rasterised at once (bounds the memory)


def _chunks(items: np.ndarray, sizes: np.ndarray) -> list[np.ndarray]:
    """Split ``items`` into consecutive runs of about ``_SAMPLE_CHUNK`` total size (bounds the memory)."""
    first = np.cumsum(sizes) - sizes
    bounds = np.unique(np.searchsorted(first, np.arange(_SAMPLE_CHUNK, int(np.sum(sizes)), _SAMPLE_CHUNK)))
    return [part for part in np.split(items, bounds) if len(part)]


def rasterise_triangles(screen: np.ndarray, width: int, height: int):
    """Z-buffer triangles given in screen space.

    Parameters
    ----------
    screen : (m, 3, 3) pixel x, pixel y, depth of each corner.

    Returns
    -------
    depth : (height·width,) nearest depth per pixel (inf where empty).
    triangle : (height·width,) the visible triangle per pixel (−1 where empty).
    weights : (height·width, 3) perspective-correct barycentric weights of the visible point.
    """
    n_pixels = width * height
    depth = np.full(n_pixels, np.inf)
    triangle = np.full(n_pixels, -1, dtype=np.int64)
    weights = np.zeros((n_pixels, 3))
    x, y = screen[..., 0], screen[..., 1]
    x0 = np.clip(np.floor(x.min(axis=1) - 0.5), 0, width).astype(np.int64)
    x1 = np.clip(np.ceil(x.max(axis=1) - 0.5), -1, width - 1).astype(np.int64)
    y0 = np.clip(np.floor(y.min(axis=1) - 0.5), 0, height).astype(np.int64)
    y1 = np.clip(np.ceil(y.max(axis=1) - 0.5), -1, height - 1).astype(np.int64)
    box_w, box_h = np.maximum(x1 - x0 + 1, 0), np.maximum(y1 - y0 + 1, 0)
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    drawn = np.flatnonzero((box_w * box_h > 0) & (np.abs(area) > 1e-12))
    for part in _chunks(drawn, box_w[drawn] * box_h[drawn]):
        sizes = box_w[part] * box_h[part]
        run, k = ragged_arange(sizes)
        t = part[run]
        px = x0[t] + k % box_w[t] + 0.5
        py = y0[t] + k // box_w[t] + 0.5
        # Edge functions → screen-space barycentrics.
        b1 = ((px - x[t, 0]) * (y[t, 2] - y[t, 0]) - (x[t, 2] - x[t, 0]) * (py - y[t, 0])) / area[t]
        b2 = ((x[t, 1] - x[t, 0]) * (py - y[t, 0]) - (px - x[t, 0]) * (y[t, 1] - y[t, 0])) / area[t]
        b0 = 1 - b1 - b2
        inside = (b0 >= 0) & (b1 >= 0) & (b2 >= 0)
        t, px, py, bary = t[inside], px[inside], py[inside], np.stack([b0, b1, b2], 1)[inside]
        # 1/depth is linear in screen space: perspective-correct depth and weights.
        inverse = bary / screen[t, :, 2]
        z = 1 / inverse.sum(axis=1)
        pixel = (py.astype(np.int64)) * width + px.astype(np.int64)
        order = np.lexsort((z, pixel))
        first = order[np.r_[True, pixel[order][1:] != pixel[order][:-1]]]
        closer = z[first] < depth[pixel[first]]
        winner = first[closer]
        depth[pixel[winner]] = z[winner]
        triangle[pixel[winner]] = t[winner]
        weights[pixel[winner]] = inverse[winner] * z[winner, None]
    return depth, triangle, weights


def rasterise_curves(screen: np.ndarray, counts: np.ndarray, surface_depth: np.ndarray, bias: float,
                      width: int, height: int):
    """Draw polylines as one-pixel lines, depth-tested against ``surface_depth`` and each other.

    Parameters
    ----------
    screen : (k, 3) pixel x, pixel y, depth of every curve vertex.
    counts : (c,) vertices per curve.
    surface_depth : (height·width,) depth of the meshes; a hair sample shows where it is nearer
        than the surface plus ``bias`` (roots sit exactly on the skin).

    Returns
    -------
    vertex : (height·width,) the first vertex of the visible segment per pixel (−1 where none).
    along : (height·width,) how far along its curve the visible point is, 0 (root) … 1 (tip).
    """
    n_pixels = width * height
    vertex = np.full(n_pixels, -1, dtype=np.int64)
    along = np.zeros(n_pixels)
    segment_curve = np.repeat(np.arange(len(counts)), np.maximum(counts - 1, 0))
    if len(segment_curve) == 0:
        return vertex, along
    ends = np.cumsum(counts)
    is_last = np.zeros(len(screen), dtype=bool)
    is_last[ends[counts > 0] - 1] = True
    seg_start = np.flatnonzero(~is_last)
    per_curve = np.maximum(counts[segment_curve] - 1, 1)
    segment_along = (seg_start - (ends - counts)[segment_curve]) / per_curve
    a = screen[seg_start].astype(np.float32)
    delta = screen[seg_start + 1].astype(np.float32) - a
    # One sample per pixel along the major axis leaves no gap in an 8-connected line.
    steps = np.minimum(np.maximum(np.abs(delta[:, 0]), np.abs(delta[:, 1])), 2 * (width + height))
    samples = np.ceil(steps).astype(np.int64) + 1
    first_sample = np.cumsum(samples) - samples
    total = int(samples.sum())

    # Depth and sample number packed in one integer: one np.minimum.at keeps the nearest sample.
    id_bits = max(total - 1, 1).bit_length()
    depth_levels = (1 << (62 - id_bits)) - 1
    z_low, z_high = float(screen[:, 2].min()), float(screen[:, 2].max())
    z_scale = depth_levels / max(z_high - z_low, 1e-30)
    nearest = np.full(n_pixels, np.iinfo(np.int64).max, dtype=np.int64)
    for part in _chunks(np.arange(len(samples)), samples):
        n = samples[part]
        sample = np.arange(first_sample[part[0]], first_sample[part[-1]] + n[-1])
        f = ((sample - np.repeat(first_sample[part], n)) / np.repeat(np.maximum(n - 1, 1), n)).astype(np.float32)
        px = np.floor(np.repeat(a[part, 0], n) + np.repeat(delta[part, 0], n) * f).astype(np.int64)
        py = np.floor(np.repeat(a[part, 1], n) + np.repeat(delta[part, 1], n) * f).astype(np.int64)
        z = np.repeat(a[part, 2], n) + np.repeat(delta[part, 2], n) * f
        ok = (px >= 0) & (px < width) & (py >= 0) & (py < height)
        pixel = py[ok] * width + px[ok]
        z = z[ok]
        seen = z < surface_depth[pixel] + bias
        key = (np.clip((z[seen] - z_low) * z_scale, 0, depth_levels).astype(np.int64) << id_bits) | sample[ok][seen]
        np.minimum.at(nearest, pixel[seen], key)
    hit = np.flatnonzero(nearest != np.iinfo(np.int64).max)
    sample = nearest[hit] & ((1 << id_bits) - 1)
    segment = np.searchsorted(first_sample, sample, side="right") - 1
    fraction = (sample - first_sample[segment]) / np.maximum(samples[segment] - 1, 1)
    vertex[hit] = seg_start[segment]
    along[hit] = segment_along[segment] + fraction / per_curve[segment]
    return vertex, along
