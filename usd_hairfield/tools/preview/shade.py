"""The preview's shading: background gradient, headlight-lit meshes and Kajiya–Kay hair, in linear RGB."""

from __future__ import annotations

import numpy as np

from .camera import project
from .raster import rasterise_curves, rasterise_triangles
from .scene import Scene

#: Background, linear RGB, top of the picture → bottom.
BACKGROUND = ((0.16, 0.18, 0.22), (0.05, 0.055, 0.065))

_AMBIENT = 0.18
_ROOT_SHADE = 0.6  # hair brightness at the root (1 at the tip): separates overlapping hairs


def shade_scene(scene: Scene, width: int, height: int, view) -> np.ndarray:
    """Rasterise and light ``scene`` seen through ``view``: its (height, width, 3) linear-RGB picture.

    Parameters
    ----------
    scene : the world-space triangles and curves (:func:`.scene.collect_scene`).
    width, height : picture size, pixels.
    view : ``(rotation, eye, focal)`` of :func:`.camera.frame_camera` or :func:`.camera.usd_camera`.
        Triangles with a corner behind the eye are left out.
    """
    every_point = np.concatenate([scene.triangle_points.reshape(-1, 3), scene.curve_points])
    rotation, eye, focal = view
    extent = np.linalg.norm(every_point.max(axis=0) - every_point.min(axis=0))
    near = 1e-6 * max(extent, 1e-9)

    rows = np.linspace(0, 1, height)[:, None, None]
    top, bottom = (np.asarray(c) for c in BACKGROUND)
    picture = np.broadcast_to(top + (bottom - top) * rows, (height, width, 3)).reshape(-1, 3).copy()

    surface_depth = np.full(width * height, np.inf)
    in_front = np.einsum("tkj,j->tk", scene.triangle_points - eye, rotation[2]).min(axis=1, initial=np.inf) > near
    if in_front.any():
        kept = np.flatnonzero(in_front)
        screen = project(scene.triangle_points[kept], rotation, eye, focal, width, height, near)
        surface_depth, triangle, weights = rasterise_triangles(screen, width, height)
        hit = np.flatnonzero(triangle >= 0)
        t = kept[triangle[hit]]
        normal = np.einsum("pk,pkj->pj", weights[hit], scene.triangle_normals[t])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        position = np.einsum("pk,pkj->pj", weights[hit], scene.triangle_points[t])
        to_eye = eye - position
        to_eye /= np.maximum(np.linalg.norm(to_eye, axis=1, keepdims=True), 1e-12)
        lambert = np.abs(np.einsum("pj,pj->p", normal, to_eye))  # headlight, two-sided
        picture[hit] = scene.triangle_color[t] * (_AMBIENT + (1 - _AMBIENT) * lambert)[:, None]

    if len(scene.curve_counts):
        screen = project(scene.curve_points, rotation, eye, focal, width, height, near)
        vertex, along = rasterise_curves(screen, scene.curve_counts, surface_depth, 2e-3 * extent, width, height)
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

