"""A quick software picture of a groomed stage: shaded meshes with their hair curves drawn over them.

Everything is numpy: the meshes are rasterised with a z-buffer and lit by a headlight (two-sided
Lambert), the hair curves are drawn as one-pixel lines through their control points (exact for
linear curves, the control hull of cubic ones: close enough for a preview), sampled once per pixel,
depth-tested against the meshes and against each other, and shaded Kajiya–Kay style, darker at the
root. Polygons are fan-triangulated and smooth-shaded. Guides (``purpose = "guide"``,
e.g. the field arrows) and invisible prims are left out. The camera looks at the stage's bounds from
a three-quarter view above the front-right, honouring the stage's up axis.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from pxr import Usd, UsdGeom

from .errors import InputError, OutputError
from .io.atomic import atomic_path
from .io.layers import open_stage
from .mesh.geometry import point_normals
from .mesh.topology import fan_triangulate
from .ragged import ragged_arange
from .schema import tokens

COLOR_MODES = ("type", "direction")

#: Colour of meshes without a displayColor and of curves without one (linear RGB).
DEFAULT_SKIN = (0.7, 0.66, 0.62)
DEFAULT_HAIR = (0.35, 0.25, 0.18)
#: Background, linear RGB, top of the picture → bottom.
BACKGROUND = ((0.16, 0.18, 0.22), (0.05, 0.055, 0.065))

_AZIMUTH, _ELEVATION = np.radians(40.0), np.radians(25.0)  # the three-quarter view
_FIELD_OF_VIEW = np.radians(30.0)
_FILL = 0.9  # fraction of the picture's smaller side the stage spans
_AMBIENT = 0.18
_SAMPLE_CHUNK = 4_000_000  # pixel candidates or hair samples rasterised at once (bounds the memory)
_ROOT_SHADE = 0.6  # hair brightness at the root (1 at the tip): separates overlapping hairs


@dataclass(frozen=True)
class _Scene:
    """World-space geometry of a stage: triangles and hair polylines."""

    triangle_points: np.ndarray  # (m, 3, 3) world positions of each triangle's corners
    triangle_normals: np.ndarray  # (m, 3, 3) smooth normals at the corners
    triangle_color: np.ndarray  # (m, 3) linear RGB
    curve_points: np.ndarray  # (k, 3) all curve vertices
    curve_counts: np.ndarray  # (c,) vertices per curve
    curve_color: np.ndarray  # (c, 3) linear RGB per curve


def render_preview(path: str | os.PathLike, output_png: str | os.PathLike, *, color_by: str = "type",
                   width: int = 800, height: int = 600, frame: float | None = None,
                   guides: bool = False) -> Path:
    """Render a stage's meshes and hair curves to a picture.

    Parameters
    ----------
    path : the USD file to open.
    output_png : the picture to write (any format OpenImageIO writes; 8 bits per channel, sRGB).
    color_by : ``"type"`` colours each curve by its ``primvars:displayColor`` (the hair type);
        ``"direction"`` by its root → tip direction in world space, ``0.5 + 0.5·d`` as RGB.
    width, height : picture size, pixels.
    frame : the time code to render; default the stage's start time code if it has one, else the
        default time.
    guides : draw the guide curves (``purpose = "guide"``: the field arrows) instead of the hair.

    Returns
    -------
    The path of the written picture.

    Raises
    ------
    InputError
        The file cannot be opened, ``color_by`` is unknown, or the stage has no mesh and no curve.
    OutputError
        OpenImageIO could not write the picture.
    """
    if color_by not in COLOR_MODES:
        raise InputError(f"color_by must be one of {', '.join(COLOR_MODES)}, not {color_by!r}")
    if width < 1 or height < 1:
        raise InputError(f"picture size must be positive, not {width} × {height}")
    path = str(path)
    stage = open_stage(path)
    if frame is not None:
        time = Usd.TimeCode(frame)
    elif stage.HasAuthoredTimeCodeRange():
        time = Usd.TimeCode(stage.GetStartTimeCode())
    else:
        time = Usd.TimeCode.Default()
    scene = _collect(stage, time, color_by, guides)
    if len(scene.triangle_points) == 0 and len(scene.curve_counts) == 0:
        raise InputError("nothing to preview: no visible Mesh or BasisCurves with points", file=path)
    picture = _render(scene, width, height, UsdGeom.GetStageUpAxis(stage))
    return _write(picture, output_png)


# Gathering ---------------------------------------------------------------------------------------

def _collect(stage: Usd.Stage, time: Usd.TimeCode, color_by: str, guides: bool = False) -> _Scene:
    xforms = UsdGeom.XformCache(time)
    meshes, curves = [], []
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):  # prims, not elements
        if not prim.IsA(UsdGeom.Mesh) and not prim.IsA(UsdGeom.BasisCurves):
            continue
        imageable = UsdGeom.Imageable(prim)
        is_guide = imageable.ComputePurpose() == UsdGeom.Tokens.guide
        if imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible or (
                is_guide != (guides and prim.IsA(UsdGeom.BasisCurves))):
            continue
        points = np.asarray(UsdGeom.PointBased(prim).GetPointsAttr().Get(time) or [], dtype=np.float64)
        if len(points) == 0:
            continue
        matrix = np.asarray(xforms.GetLocalToWorldTransform(prim), dtype=np.float64)
        world = _affine(points, matrix[:3, :3], matrix[3, :3])  # USD matrices act on row vectors
        if prim.IsA(UsdGeom.Mesh):
            meshes.append(_mesh_triangles(prim, world, time))
        else:
            curves.append(_curve_polylines(prim, world, time, color_by))
    if meshes:
        tri_points, tri_normals, tri_color = (np.concatenate(parts) for parts in zip(*meshes))
    else:
        tri_points, tri_normals, tri_color = np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3))
    if curves:
        curve_points, curve_counts, curve_color = (np.concatenate(parts) for parts in zip(*curves))
    else:
        curve_points, curve_counts, curve_color = np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3))
    return _Scene(tri_points, tri_normals, tri_color, curve_points, curve_counts, curve_color)


def _display_color(prim: Usd.Prim, time: Usd.TimeCode, n_uniform: int, default) -> np.ndarray:
    """(n_uniform, 3) one colour per face/curve from a constant or uniform displayColor, else ``default``.

    Other interpolations are reduced to their first value: a preview needs one colour per element.
    """
    primvar = UsdGeom.Primvar(prim.GetAttribute(tokens.DISPLAY_COLOR))
    values = primvar.ComputeFlattened(time) if primvar else None
    if values is None or len(values) == 0:
        return np.tile(np.asarray(default, np.float64), (n_uniform, 1))
    values = np.asarray(values, dtype=np.float64).reshape(-1, 3)
    if primvar.GetInterpolation() == UsdGeom.Tokens.uniform and len(values) == n_uniform:
        return values
    return np.tile(values[0], (n_uniform, 1))


def _mesh_triangles(prim: Usd.Prim, world: np.ndarray, time: Usd.TimeCode):
    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if counts.sum() != len(indices) or (len(indices) and (indices.min() < 0 or indices.max() >= len(world))):
        raise InputError("faceVertexCounts and faceVertexIndices do not match the points",
                         prim=str(prim.GetPath()))
    tri_face, tri_corner = fan_triangulate(counts)
    triangles = indices[tri_corner]
    corners = world[triangles]
    # Two-sided lighting later makes the winding irrelevant.
    normals = point_normals(world, triangles)
    color = _display_color(prim, time, len(counts), DEFAULT_SKIN)[tri_face]
    return corners, normals[triangles], color


def _curve_polylines(prim: Usd.Prim, world: np.ndarray, time: Usd.TimeCode, color_by: str):
    counts = np.asarray(UsdGeom.BasisCurves(prim).GetCurveVertexCountsAttr().Get(time) or [], dtype=np.int64)
    if counts.sum() != len(world) or (counts < 0).any():
        raise InputError("curveVertexCounts do not add up to the number of points", prim=str(prim.GetPath()))
    if color_by == "type":
        color = _display_color(prim, time, len(counts), DEFAULT_HAIR)
    else:
        ends = np.cumsum(counts)
        has_points = counts > 0
        direction = np.zeros((len(counts), 3))
        direction[has_points] = world[ends[has_points] - 1] - world[ends[has_points] - counts[has_points]]
        length = np.linalg.norm(direction, axis=1, keepdims=True)
        unit = np.divide(direction, length, out=np.zeros_like(direction), where=length > 0)
        color = 0.5 + 0.5 * unit
    return world, counts, color


# Rasterising -------------------------------------------------------------------------------------

def _affine(points: np.ndarray, linear: np.ndarray, offset=0.0) -> np.ndarray:
    """(..., 3) row vectors ``p · linear + offset`` (einsum: numpy's matmul is slow on (n, 3) @ (3, 3))."""
    return np.einsum("...j,jk->...k", points, linear) + offset


def _camera(points: np.ndarray, up_axis: str, width: int, height: int):
    """World → camera rotation, eye and focal length (pixels) framing ``points`` in a 3/4 view."""
    low, high = points.min(axis=0), points.max(axis=0)
    centre, radius = (low + high) / 2, max(np.linalg.norm(high - low) / 2, 1e-9)
    if up_axis == UsdGeom.Tokens.z:
        up = np.array([0.0, 0.0, 1.0])
        toward_eye = np.array([np.sin(_AZIMUTH) * np.cos(_ELEVATION), -np.cos(_AZIMUTH) * np.cos(_ELEVATION),
                               np.sin(_ELEVATION)])
    else:
        up = np.array([0.0, 1.0, 0.0])
        toward_eye = np.array([np.sin(_AZIMUTH) * np.cos(_ELEVATION), np.sin(_ELEVATION),
                               np.cos(_AZIMUTH) * np.cos(_ELEVATION)])
    eye = centre + toward_eye * radius / np.sin(_FIELD_OF_VIEW / 2)
    right = np.cross(up, toward_eye)
    right /= np.linalg.norm(right)
    # Rows: camera x (right), y (up), z (forward, away from the eye); depth = z.
    rotation = np.stack([right, np.cross(toward_eye, right), -toward_eye])
    local = _affine(points - eye, rotation.T)
    depth = np.maximum(local[:, 2], 1e-9 * radius)
    spread = max(np.abs(local[:, 0] / depth).max() / width, np.abs(local[:, 1] / depth).max() / height)
    focal = _FILL / 2 / max(spread, 1e-12)
    return rotation, eye, focal


def _project(points: np.ndarray, rotation, eye, focal, width, height, near) -> np.ndarray:
    """(..., 3) world → (..., 3) pixel x, pixel y (row, down) and camera depth."""
    local = _affine(points - eye, rotation.T)
    depth = np.maximum(local[..., 2], near)
    return np.stack([width / 2 + focal * local[..., 0] / depth,
                     height / 2 - focal * local[..., 1] / depth, depth], axis=-1)


def _chunks(items: np.ndarray, sizes: np.ndarray) -> list[np.ndarray]:
    """Split ``items`` into consecutive runs of about ``_SAMPLE_CHUNK`` total size (bounds the memory)."""
    first = np.cumsum(sizes) - sizes
    bounds = np.unique(np.searchsorted(first, np.arange(_SAMPLE_CHUNK, int(np.sum(sizes)), _SAMPLE_CHUNK)))
    return [part for part in np.split(items, bounds) if len(part)]


def _rasterise_triangles(screen: np.ndarray, width: int, height: int):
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


def _rasterise_curves(screen: np.ndarray, counts: np.ndarray, surface_depth: np.ndarray, bias: float,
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


def _render(scene: _Scene, width: int, height: int, up_axis: str) -> np.ndarray:
    """(height, width, 3) linear RGB picture of ``scene``."""
    every_point = np.concatenate([scene.triangle_points.reshape(-1, 3), scene.curve_points])
    rotation, eye, focal = _camera(every_point, up_axis, width, height)
    extent = np.linalg.norm(every_point.max(axis=0) - every_point.min(axis=0))
    near = 1e-6 * max(extent, 1e-9)

    rows = np.linspace(0, 1, height)[:, None, None]
    top, bottom = (np.asarray(c) for c in BACKGROUND)
    picture = np.broadcast_to(top + (bottom - top) * rows, (height, width, 3)).reshape(-1, 3).copy()

    surface_depth = np.full(width * height, np.inf)
    if len(scene.triangle_points):
        screen = _project(scene.triangle_points, rotation, eye, focal, width, height, near)
        surface_depth, triangle, weights = _rasterise_triangles(screen, width, height)
        hit = np.flatnonzero(triangle >= 0)
        t = triangle[hit]
        normal = np.einsum("pk,pkj->pj", weights[hit], scene.triangle_normals[t])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        position = np.einsum("pk,pkj->pj", weights[hit], scene.triangle_points[t])
        to_eye = eye - position
        to_eye /= np.maximum(np.linalg.norm(to_eye, axis=1, keepdims=True), 1e-12)
        lambert = np.abs(np.einsum("pj,pj->p", normal, to_eye))  # headlight, two-sided
        picture[hit] = scene.triangle_color[t] * (_AMBIENT + (1 - _AMBIENT) * lambert)[:, None]

    if len(scene.curve_counts):
        screen = _project(scene.curve_points, rotation, eye, focal, width, height, near)
        vertex, along = _rasterise_curves(screen, scene.curve_counts, surface_depth, 2e-3 * extent, width, height)
        hit = np.flatnonzero(vertex >= 0)
        v = vertex[hit]
        curve = np.searchsorted(np.cumsum(scene.curve_counts), v, side="right")
        # Kajiya–Kay diffuse under the headlight: a fibre is brightest seen side-on.
        tangent = scene.curve_points[v + 1] - scene.curve_points[v]
        to_eye = eye - scene.curve_points[v]
        cosine = np.einsum("pj,pj->p", tangent, to_eye) / np.maximum(
            np.linalg.norm(tangent, axis=1) * np.linalg.norm(to_eye, axis=1), 1e-30)
        side_on = np.sqrt(np.clip(1 - cosine ** 2, 0, 1))
        shade = (_ROOT_SHADE + (1 - _ROOT_SHADE) * along[hit]) * (_AMBIENT + (1 - _AMBIENT) * side_on)
        picture[hit] = scene.curve_color[curve] * shade[:, None]
    return picture.reshape(height, width, 3)


# Writing -----------------------------------------------------------------------------------------

def _srgb(linear: np.ndarray) -> np.ndarray:
    linear = np.clip(linear, 0, 1)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def _write(picture: np.ndarray, output: str | os.PathLike) -> Path:
    output = Path(output)
    pixels = np.round(_srgb(picture) * 255).astype(np.uint8)
    height, width = pixels.shape[:2]
    with atomic_path(output) as temporary:
        image = oiio.ImageOutput.create(str(temporary))
        if image is None:
            raise OutputError(f"OpenImageIO cannot write this format: {oiio.geterror()}", file=str(output))
        spec = oiio.ImageSpec(width, height, 3, oiio.UINT8)
        spec.attribute("oiio:ColorSpace", "sRGB")
        ok = image.open(str(temporary), spec) and image.write_image(pixels)
        error = image.geterror() if not ok or image.has_error else ""
        image.close()
        if not ok or error:
            raise OutputError(f"OpenImageIO could not write the picture: {error or 'unknown error'}",
                              file=str(output))
    return output
