"""The preview's view: a camera orbiting the stage's bounds, or a USD camera; the projection to pixels."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from ...errors import InputError

#: The default view: three-quarter, above the front-right (degrees).
AZIMUTH, ELEVATION = 40.0, 25.0
_FIELD_OF_VIEW = np.radians(30.0)
_FILL = 0.9  # fraction of the picture's smaller side the stage spans


def affine(points: np.ndarray, linear: np.ndarray, offset=0.0) -> np.ndarray:
    """(..., 3) row vectors ``p · linear + offset`` (einsum: numpy's matmul is slow on (n, 3) @ (3, 3))."""
    return np.einsum("...j,jk->...k", points, linear) + offset


def frame_camera(points: np.ndarray, up_axis: str, width: int, height: int, azimuth: float = AZIMUTH,
                 elevation: float = ELEVATION):
    """World → camera rotation, eye and focal length framing ``points`` from a direction.

    Parameters
    ----------
    points : (n, 3) world positions to frame.
    up_axis : the stage's up axis token (``"Y"`` or ``"Z"``).
    width, height : picture size, pixels.
    azimuth : degrees about the up axis, 0 = from the front (+Z for Y up, −Y for Z up), 90 = from
        the right (+X).
    elevation : degrees above the horizon, −90 (from below) to 90 (from above).

    Returns
    -------
    rotation : (3, 3) rows = camera right, up and forward (away from the eye) in world space.
    eye : (3,) the camera's position, world units.
    focal : focal length, pixels.
    """
    if not -90.0 <= elevation <= 90.0:
        raise InputError(f"elevation must be in -90..90 degrees, not {elevation}")
    low, high = points.min(axis=0), points.max(axis=0)
    centre, radius = (low + high) / 2, max(np.linalg.norm(high - low) / 2, 1e-9)
    az, el = np.radians(azimuth), np.radians(elevation)
    # In (right-at-azimuth-0, up, front) terms, then to the stage's axes; right stays level, so the
    # view straight from above or below is defined too.
    toward_eye = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    right = np.array([np.cos(az), 0.0, -np.sin(az)])
    if up_axis == UsdGeom.Tokens.z:
        to_stage = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])   # up → +Z, front → −Y
        toward_eye, right = toward_eye @ to_stage, right @ to_stage
    eye = centre + toward_eye * radius / np.sin(_FIELD_OF_VIEW / 2)
    # Rows: camera x (right), y (up), z (forward, away from the eye); depth = z.
    rotation = np.stack([right, np.cross(toward_eye, right), -toward_eye])
    local = affine(points - eye, rotation.T)
    depth = np.maximum(local[:, 2], 1e-9 * radius)
    spread = max(np.abs(local[:, 0] / depth).max() / width, np.abs(local[:, 1] / depth).max() / height)
    focal = _FILL / 2 / max(spread, 1e-12)
    return rotation, eye, focal


def usd_camera(stage: Usd.Stage, path: str, time, width: int):
    """The view through the USD camera at ``path``: ``(rotation, eye, focal)`` as :func:`frame_camera`
    returns them; the horizontal aperture fills the picture's width.

    Raises
    ------
    InputError
        No prim there, not a Camera, or an orthographic one.
    """
    prim = stage.GetPrimAtPath(path) if _is_prim_path(path) else None
    if not prim:
        raise InputError(f"no camera at {path}")
    if not prim.IsA(UsdGeom.Camera):
        raise InputError(f"{path} is a {prim.GetTypeName() or 'typeless prim'}, not a Camera")
    camera = UsdGeom.Camera(prim).GetCamera(time)
    if camera.projection != Gf.Camera.Perspective:
        raise InputError(f"{path} is an orthographic camera; the preview looks through perspective ones")
    matrix = np.asarray(camera.transform, dtype=np.float64)        # camera → world, row vectors
    axes = matrix[:3, :3] / np.linalg.norm(matrix[:3, :3], axis=1, keepdims=True)
    rotation = np.stack([axes[0], axes[1], -axes[2]])              # USD cameras look down −Z
    focal = width * camera.focalLength / camera.horizontalAperture
    return rotation, matrix[3, :3], focal


def _is_prim_path(path: str) -> bool:
    """Whether ``path`` is an absolute prim path (``Usd.Stage.GetPrimAtPath`` raises on others)."""
    return Sdf.Path.IsValidPathString(path) and Sdf.Path(path).IsAbsolutePath() and Sdf.Path(path).IsPrimPath()


def project(points: np.ndarray, rotation, eye, focal, width, height, near) -> np.ndarray:
    """(..., 3) world → (..., 3) pixel x, pixel y (row, down) and camera depth (clamped to ``near``)."""
    local = affine(points - eye, rotation.T)
    depth = np.maximum(local[..., 2], near)
    return np.stack([width / 2 + focal * local[..., 0] / depth,
                     height / 2 - focal * local[..., 1] / depth, depth], axis=-1)
