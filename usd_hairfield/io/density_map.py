"""Painted density maps (``asset hairfield:densityMap``): read through OpenImageIO, sampled at root UVs.

The same UV convention as the direction maps (:mod:`usd_hairfield.io.maps`): ``st = (0, 0)`` is the
bottom-left corner of the image, texel centres at ``(i + 0.5) / res``; sampling is bilinear with the
border texels extended (clamped) beyond the image.
"""

from __future__ import annotations

import logging
import os
from typing import TYPE_CHECKING

import numpy as np

from ..errors import MapError
from ..schema import tokens

if TYPE_CHECKING:
    from ..mesh.read import MeshInput

log = logging.getLogger("usd_hairfield")


def painted_density_scale(source: "MeshInput") -> np.ndarray | None:
    """(m, 3) the mesh's painted density map (first channel, 0..1) at every triangle corner's UV.

    The map scales the density at the corners, so its detail is resolved at the mesh's resolution.
    None where the mesh has no map, or has one but no ``primvars:st`` (a warning then).
    """
    if not source.density_map:
        return None
    if source.st is None:
        log.warning("%s: %s is ignored because the mesh has no primvars:st", source.prim_path,
                    tokens.DENSITY_MAP)
        return None
    m = len(source.mesh.triangles)
    corners = np.repeat(np.arange(m), 3)
    weights = np.tile(np.eye(3), (m, 1))
    return read_density_map(source.density_map, source.st, corners, weights).reshape(m, 3)


def read_density_map(path: str | os.PathLike, st: np.ndarray, triangle: np.ndarray,
                     barycentric: np.ndarray) -> np.ndarray:
    """The painted map's value at each root.

    Parameters
    ----------
    path : the image file (any format OIIO reads). Its first channel is used (a grayscale map, or
        the red channel of a colour one), as stored: 8- and 16-bit files give ``0..1``, float files
        their values; no colour-space conversion is applied.
    st : (m, 3, 2) float array, the UV of every triangle corner.
    triangle : (h,) int array, each root's triangle.
    barycentric : (h, 3) float array, each root's weights for that triangle's corners.

    Returns
    -------
    (h,) float64 array, never NaN.

    Raises
    ------
    MapError
        The file cannot be read (the message names it and gives OIIO's reason) or holds NaN.
    """
    image = read_image(path)[..., 0]
    uv = np.einsum("hk,hkj->hj", np.asarray(barycentric, dtype=np.float64),
                   np.asarray(st, dtype=np.float64)[np.asarray(triangle, dtype=np.int64)])
    return sample_bilinear(image, uv)


def read_image(path: str | os.PathLike) -> np.ndarray:
    """(height, width, channels) float32 pixels of an image file, row 0 at the top, alpha unassociated."""
    import OpenImageIO as oiio  # loads only when a map is read

    config = oiio.ImageSpec()
    # Keep painted or encoded values as stored: no premultiplication by alpha on reading.
    config.attribute("oiio:UnassociatedAlpha", 1)
    buf = oiio.ImageBuf(str(path), 0, 0, config)
    pixels = buf.get_pixels(oiio.FLOAT)
    if buf.has_error or pixels is None:
        reason = " ".join(f"{buf.geterror()} {oiio.geterror()}".split()) or "no reason given"
        raise MapError(f"cannot read the image: {reason}", file=str(path))
    spec = buf.spec()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    if not np.isfinite(pixels).all():
        raise MapError("the image holds NaN or infinite values", file=str(path))
    return pixels


def sample_bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples of an image at UVs (``st = (0, 0)`` at the bottom-left, texel centres).

    Parameters
    ----------
    image : (height, width) or (height, width, c) array, row 0 at the top.
    uv : (h, 2) float array.

    Returns
    -------
    (h,) or (h, c) float64 array.
    """
    height, width = image.shape[:2]
    uv = np.nan_to_num(np.asarray(uv, dtype=np.float64))
    x = np.clip(uv[:, 0] * width - 0.5, 0.0, width - 1.0)
    y = np.clip((1.0 - uv[:, 1]) * height - 0.5, 0.0, height - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), width - 2 if width > 1 else 0)
    y0 = np.minimum(np.floor(y).astype(np.int64), height - 2 if height > 1 else 0)
    x1, y1 = np.minimum(x0 + 1, width - 1), np.minimum(y0 + 1, height - 1)
    fx, fy = x - x0, y - y0
    if image.ndim == 3:
        fx, fy = fx[:, None], fy[:, None]
    image = np.asarray(image, dtype=np.float64)
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy
