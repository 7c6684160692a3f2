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
  (texel centres). UVs outside ``[0, 1]`` are clipped away (no UDIM tiles, no wrapping).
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
import re
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from ..errors import MapError, OutputError
from ..mesh.geometry import (normalize_rows, project_to_tangent, triangle_areas, valid_triangles,
                             vertex_normals)
from ..mesh.topology import TriMesh
from ..ragged import ragged_arange
from .atomic import atomic_path

#: File formats the baker writes, by the suffix OpenImageIO chooses the writer from.
FORMAT_SUFFIXES = {"exr": ".exr", "png": ".png", "tif": ".tif"}
_SUFFIX_FORMATS = {".exr": "exr", ".png": "png", ".tif": "tif", ".tiff": "tif"}

#: Candidate texels (bounding-box texels of the triangles) tested at once; bounds the rasteriser's
#: memory to a few hundred MB however large the map.
RASTER_CHUNK = 1 << 21
#: Texels handed to the field at once.
FIELD_CHUNK = 1 << 20
#: Triangles whose UV area is below this fraction of a texel's area cannot be rasterised on their own
#: (their barycentrics are ill-conditioned); their neighbours and the dilation cover them.
MIN_UV_AREA_TEXELS = 1e-8


def direction_map_name(mesh_prim_path: str, file_format: str | None = None) -> str:
    """File name (under ``textures/``) of a mesh's direction map.

    ``/A/B/Body`` → ``A_B_Body_direction.exr``: the prim path with ``/`` (and any character that is
    not a letter, digit, ``-`` or ``_``, e.g. variant selections) replaced by ``_``.

    Parameters
    ----------
    mesh_prim_path : str, the mesh's prim path.
    file_format : ``'exr'`` (default), ``'png'`` or ``'tif'``.
    """
    fmt = _check_format(file_format or "exr")
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", mesh_prim_path.strip("/")) or "mesh"
    return f"{stem}_direction{FORMAT_SUFFIXES[fmt]}"


def tangent_frames(mesh: TriMesh, st: np.ndarray, triangle: np.ndarray, barycentric: np.ndarray,
                   normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The map's tangent frame ``(T, B)`` at points of the mesh (the convention of the module).

    Parameters
    ----------
    mesh : TriMesh.
    st : (m, 3, 2) float array, the UV of every triangle corner.
    triangle : (h,) int array, the triangle of each point.
    barycentric : (h, 3) float array, the point's weights for that triangle's corners.
    normals : (h, 3) float array, unit smooth normals at the points (``field.normals``); default the
        barycentric blend of the mesh's area-weighted vertex normals.

    Returns
    -------
    T, B : (h, 3) float64 unit vectors, mesh-local. ``T`` is ``∂P/∂u`` projected onto the plane normal
        to ``normals``; where it vanishes (degenerate UVs, or ``u`` constant along the triangle) ``T``
        is ``∂P/∂v × N``, then any unit vector normal to ``N``. ``B = N × T``.
    """
    triangle = np.asarray(triangle, dtype=np.int64)
    barycentric = np.asarray(barycentric, dtype=np.float64)
    if normals is None:
        normals = np.einsum("hk,hkj->hj", barycentric, vertex_normals(mesh)[mesh.triangles[triangle]])
    normal = normalize_rows(np.asarray(normals, dtype=np.float64))
    dpdu, dpdv = _uv_derivatives(mesh, np.asarray(st, dtype=np.float64))
    tangent = project_to_tangent(dpdu[triangle], normal)
    tiny = _tiny_length(mesh)
    missing = np.linalg.norm(tangent, axis=1) <= tiny
    tangent[missing] = np.cross(project_to_tangent(dpdv[triangle[missing]], normal[missing]), normal[missing])
    missing = np.linalg.norm(tangent, axis=1) <= tiny
    # Any axis not parallel to N gives a tangent; pick the world axis least aligned with it.
    axis = np.eye(3)[np.argmin(np.abs(normal[missing]), axis=1)]
    tangent[missing] = project_to_tangent(axis, normal[missing])
    tangent = normalize_rows(tangent, fallback=(1.0, 0.0, 0.0))
    return tangent, np.cross(normal, tangent)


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
    finite = np.isfinite(st).all(axis=(1, 2))
    # Texel units: texel (i, j) spans [i, i + 1) × [j, j + 1), its centre is at + 0.5.
    uv = np.where(finite[:, None, None], st, 0.0) * res
    edge_1, edge_2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    double_area = edge_1[:, 0] * edge_2[:, 1] - edge_1[:, 1] * edge_2[:, 0]
    usable = (valid_triangles(mesh, triangle_areas(mesh)) & finite
              & (np.abs(double_area) > 2 * MIN_UV_AREA_TEXELS))
    tri, texel = _rasterise(uv, usable, res)
    if len(tri) == 0:
        raise MapError("no triangle with usable UVs lies inside the 0..1 UV square; nothing to bake")

    rg = np.zeros((len(tri), 2), dtype=np.float64)
    for start in range(0, len(tri), FIELD_CHUNK):
        part = slice(start, start + FIELD_CHUNK)
        bary = _texel_barycentrics(uv, tri[part], texel[part], res)
        rg[part] = _field_on_frame(mesh, st, field, tri[part], bary)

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
    path, fmt = _resolve_path(Path(path), file_format)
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


# --- rasterisation ----------------------------------------------------------------------------------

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


def _texel_barycentrics(uv: np.ndarray, triangle: np.ndarray, texel: np.ndarray, res: int) -> np.ndarray:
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


# --- frames ---------------------------------------------------------------------------------------

def _field_on_frame(mesh, st, field, tri, bary) -> np.ndarray:
    """(k, 2) the unit field direction's components on (T, B) at the given points."""
    direction = np.asarray(field.directions(mesh, tri, bary), dtype=np.float64)
    normal = np.asarray(field.normals(mesh, tri, bary), dtype=np.float64)
    tangent, bitangent = tangent_frames(mesh, st, tri, bary, normal)
    rg = np.stack([np.einsum("kj,kj->k", direction, tangent),
                   np.einsum("kj,kj->k", direction, bitangent)], axis=1)
    rg[~np.isfinite(rg).all(axis=1)] = 0.0
    # A direction along the normal has no tangential part: fall back to T rather than write zero.
    return normalize_rows(rg, fallback=(1.0, 0.0), tiny=1e-12)


def _uv_derivatives(mesh: TriMesh, st: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3) ``∂P/∂u`` and ``∂P/∂v`` of every triangle, scene units per UV unit (zero where the UVs are
    degenerate)."""
    p = mesh.points[mesh.triangles]
    dp1, dp2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    du1, dv1 = (st[:, 1] - st[:, 0]).T
    du2, dv2 = (st[:, 2] - st[:, 0]).T
    det = du1 * dv2 - du2 * dv1
    ok = np.isfinite(det) & (np.abs(det) > 1e-30)
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)[:, None]
    dpdu = (dv2[:, None] * dp1 - dv1[:, None] * dp2) * inv
    dpdv = (du1[:, None] * dp2 - du2[:, None] * dp1) * inv
    return np.nan_to_num(dpdu), np.nan_to_num(dpdv)


def _tiny_length(mesh: TriMesh) -> float:
    """A length below which a UV derivative is numerically zero for this mesh (scene units per UV)."""
    return 1e-9 * max(float(np.ptp(mesh.points, axis=0).max()), 1e-30)


# --- dilation and files ------------------------------------------------------------------------------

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


# --- arguments -------------------------------------------------------------------------------------

def _check_format(file_format: str) -> str:
    fmt = file_format.lower().lstrip(".")
    fmt = _SUFFIX_FORMATS.get("." + fmt, fmt)
    if fmt not in FORMAT_SUFFIXES:
        raise MapError(f"unsupported direction map format {file_format!r} (use exr, png or tif)")
    return fmt


def _resolve_path(path: Path, file_format: str | None) -> tuple[Path, str]:
    suffix = path.suffix.lower()
    if not suffix:
        fmt = _check_format(file_format or "exr")
        return path.with_suffix(FORMAT_SUFFIXES[fmt]), fmt
    if suffix not in _SUFFIX_FORMATS:
        raise MapError(f"unsupported direction map suffix {path.suffix!r} (use .exr, .png or .tif)",
                       file=str(path))
    fmt = _SUFFIX_FORMATS[suffix]
    if file_format is not None and _check_format(file_format) != fmt:
        raise MapError(f"file_format {file_format!r} does not match the suffix {path.suffix!r}",
                       file=str(path))
    return path, fmt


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
