"""Direction maps: the interpolated field baked into UV space and written through OpenImageIO (SPEC §6).

Conventions (see ``docs/direction-maps.md`` for how to consume the maps):

* **Tangent frame.** ``T`` is ``∂P/∂u`` of the triangle a point lies on (``u`` = ``st[..., 0]``), projected
  onto the tangent plane of the smooth normal ``N`` at that point and normalised; ``B = N × T``. On a
  mirrored UV island (negative UV area) ``∂P/∂u`` still defines ``T`` and ``B`` is still ``N × T``, so
  ``B`` then points towards *decreasing* ``v``: a reader that rebuilds the frame the same way decodes
  the same direction.
* **Channels.** R, G are the unit field direction's components on ``T`` and ``B``, B is 0 and A is the
  coverage: 1 on every texel a UV island touches (conservative rasterisation, so that bilinear or
  nearest sampling at any point of an island sees coverage), 0 elsewhere. Outside the islands R, G are
  dilated with OIIO's push-pull hole filling and re-normalised, so filtering across island borders
  never blends in a zero direction.
* **Image layout.** ``st = (0, 0)`` is the bottom-left corner of the image (USD); OIIO's row 0 is the
  top, so image row ``r`` holds ``v = 1 - (r + 0.5) / res`` and column ``c`` holds ``u = (c + 0.5) / res``
  (texel centres). UVs outside ``[0, 1]`` are clipped away (no wrapping); a UDIM mesh bakes one
  map per tile, each from its tile's UVs moved into the square (:mod:`usd_hairfield.io.udim`).
* **Overlaps.** Where islands overlap, a texel whose centre lies inside a triangle beats one the triangle
  merely touches, and among equals the triangle with the lowest index wins: the result does not depend
  on chunking.
* **Files.** EXR: half floats (≈ 0.03° of direction resolution), zip compressed, R, G in ``[-1, 1]``.
  PNG and TIFF: 8 bit with the flow-map encoding ``0.5 + 0.5·v`` on R, G, B (so B stores 128) and
  A = coverage·255, stored as *unassociated* alpha: read them with ``oiio:UnassociatedAlpha = 1`` or
  the dilated directions outside the islands are multiplied away. ``make_tx`` also writes a mip-mapped
  ``.tx`` beside the map (``path.with_suffix(".tx")``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from ..errors import MapError, OutputError
from ..mesh.geometry import normalize_rows
from ..mesh.topology import TriMesh
from .atomic import atomic_path
from .map_formats import resolve_path
from .tangent_frames import field_on_frame
from .uv_raster import texel_barycentrics, texel_triangles

#: Texels handed to the field at once.
FIELD_CHUNK = 1 << 20


def direction_map_pixels(mesh: TriMesh, st: np.ndarray, field, resolution: int) -> np.ndarray:
    """Rasterise the field into UV space: the direction map's pixels, dilated, as they are written.

    Parameters
    ----------
    mesh : TriMesh.
    st : (m, 3, 2) float array, the UV of every triangle corner (faceVarying data flattened to
        triangle corners by the caller).
    field : an object with ``directions(mesh, triangle, barycentric) -> (h, 3)`` unit tangent
        directions and ``normals(mesh, triangle, barycentric) -> (h, 3)`` unit smooth normals.
    resolution : int, width and height of the map in texels.

    Returns
    -------
    (resolution, resolution, 4) float32 array, row 0 at the top (``v`` near 1): R, G the direction
    on (T, B) in ``[-1, 1]``, B = 0, A = coverage (1 or 0). Never NaN.

    Raises
    ------
    MapError
        ``st`` has the wrong shape or no usable triangle has UVs inside ``[0, 1]²``.
    """
    res = _check_resolution(resolution)
    st = _check_st(mesh, st)
    uv, tri, texel = texel_triangles(mesh, st, res)
    if len(tri) == 0:
        raise MapError("no triangle with usable UVs lies inside the 0..1 UV square; nothing to bake")

    rg = np.zeros((len(tri), 2), dtype=np.float64)
    for start in range(0, len(tri), FIELD_CHUNK):
        part = slice(start, start + FIELD_CHUNK)
        bary = texel_barycentrics(uv, tri[part], texel[part], res)
        rg[part] = field_on_frame(mesh, st, field, tri[part], bary)

    pixels = np.zeros((res * res, 4), dtype=np.float32)
    pixels[texel, 0:2] = rg
    pixels[texel, 3] = 1.0
    # Rasterised with v up; the image stores the top row first.
    pixels = pixels.reshape(res, res, 4)[::-1].copy()
    return _dilate(pixels)


def bake_direction_map(mesh: TriMesh, st: np.ndarray, field, path: str | os.PathLike, *,
                       resolution: int = 1024, file_format: str | None = None,
                       make_tx: bool = False) -> Path:
    """Bake a mesh's direction map and write it atomically through OpenImageIO.

    Parameters
    ----------
    mesh, st, field, resolution : see :func:`direction_map_pixels`.
    path : the file to write. Without a suffix the format's suffix is appended.
    file_format : ``'exr'`` (half float), ``'png'`` or ``'tif'`` (8 bit, ``0.5 + 0.5·v``); default from
        the path's suffix, else ``'exr'``.
    make_tx : also write a mip-mapped texture ``path.with_suffix(".tx")`` with OIIO's ``make_texture``.

    Returns
    -------
    Path, the map written (the ``.tx``, if any, lies beside it).

    Raises
    ------
    MapError
        Bad arguments, nothing to bake, or the file could not be written (the message names the file
        and OIIO's or the system's reason; no partial or temporary file is left behind).
    """
    path, fmt = resolve_path(Path(path), file_format)
    pixels = direction_map_pixels(mesh, st, field, resolution)
    buf = _image_buffer(pixels, fmt, path)
    _write(buf, path, lambda temporary: buf.write(str(temporary)))
    if make_tx:
        config = oiio.ImageSpec()
        # Islands are dilated up to the atlas border: clamp there rather than fade to black.
        config.attribute("wrapmodes", "clamp,clamp")
        if fmt != "exr":
            config.attribute("oiio:UnassociatedAlpha", 1)
        _write(buf, path.with_suffix(".tx"),
               lambda temporary: oiio.ImageBufAlgo.make_texture(oiio.MakeTxTexture, buf, str(temporary),
                                                                config))
    return path


def _dilate(pixels: np.ndarray) -> np.ndarray:
    """Fill R, G outside the islands by push-pull (OIIO), re-normalise them, restore A = coverage."""
    res = pixels.shape[0]
    spec = oiio.ImageSpec(res, res, 4, oiio.FLOAT)
    buf = oiio.ImageBuf(spec)
    # Coverage is 0 or 1, so the rasterised RGB is already premultiplied, as push-pull expects.
    if not buf.set_pixels(oiio.ROI(), pixels):
        raise MapError(f"OpenImageIO could not take the raster: {_oiio_error(buf)}")
    filled = oiio.ImageBufAlgo.fillholes_pushpull(buf)
    if filled.has_error:
        raise MapError(f"OpenImageIO push-pull dilation failed: {_oiio_error(filled)}")
    out = np.array(filled.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(res, res, 4)
    outside = pixels[..., 3] == 0
    # Blends of opposite directions shorten: keep their direction, give them unit length.
    out[..., 0:2] = np.where(outside[..., None], normalize_rows(np.nan_to_num(out[..., 0:2]),
                                                                fallback=(0.0, 0.0), tiny=1e-6),
                             pixels[..., 0:2])
    out[..., 2] = 0.0
    out[..., 3] = pixels[..., 3]
    return out


def _image_buffer(pixels: np.ndarray, fmt: str, path: Path) -> oiio.ImageBuf:
    res = pixels.shape[0]
    if fmt == "exr":
        spec = oiio.ImageSpec(res, res, 4, oiio.HALF)
        spec.attribute("compression", "zip")
        data = pixels
    else:
        spec = oiio.ImageSpec(res, res, 4, oiio.UINT8)
        # The directions outside the islands must survive: alpha is straight, not premultiplied.
        spec.attribute("oiio:UnassociatedAlpha", 1)
        encoded = pixels.copy()
        encoded[..., 0:3] = 0.5 + 0.5 * pixels[..., 0:3]
        data = np.clip(np.rint(encoded * 255.0), 0, 255).astype(np.uint8)
    spec.attribute("Software", "usd_hairfield")
    spec.attribute("ImageDescription", "hair direction map: R,G = direction on (T = dP/du, B = N x T)")
    buf = oiio.ImageBuf(spec)
    if not buf.set_pixels(oiio.ROI(), data):
        raise MapError(f"OpenImageIO could not take the pixels: {_oiio_error(buf)}", file=str(path))
    return buf


def _write(buf: oiio.ImageBuf, final: Path, write) -> None:
    """Run ``write(temporary_path) -> bool`` inside :func:`atomic_path`; any failure → MapError."""
    try:
        with atomic_path(final) as temporary:
            if not write(temporary) or buf.has_error:
                raise MapError(f"OpenImageIO could not write the map: {_oiio_error(buf)}", file=str(final))
    except MapError:
        raise
    except OutputError as exc:
        raise MapError(exc.problem, file=str(final)) from exc
    except OSError as exc:
        raise MapError(f"cannot write the map: {exc.strerror or exc}", file=str(final)) from exc


def _oiio_error(buf: oiio.ImageBuf | None = None) -> str:
    """OIIO's pending error messages (the buffer's, then the global one) as one line."""
    messages = [buf.geterror() if buf is not None else "", oiio.geterror()]
    text = " ".join(" ".join(m.split()) for m in messages if m)
    return text or "no reason given"


def _check_resolution(resolution) -> int:
    try:
        res = int(resolution)
    except (TypeError, ValueError):
        res = 0
    if res != resolution or not 1 <= res <= 32768:
        raise MapError(f"direction map resolution must be an integer in 1..32768, not {resolution!r}")
    return res


def _check_st(mesh: TriMesh, st) -> np.ndarray:
    st = np.asarray(st, dtype=np.float64)
    if st.shape != (len(mesh.triangles), 3, 2):
        raise MapError(f"st must give a UV per triangle corner, shape ({len(mesh.triangles)}, 3, 2), "
                       f"not {st.shape}")
    return st
