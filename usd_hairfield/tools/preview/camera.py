"""The preview's view: a three-quarter camera framing the stage's bounds, and the projection to pixels."""

from __future__ import annotations

import numpy as np
from pxr import UsdGeom

_AZIMUTH, _ELEVATION = np.radians(40.0), np.radians(25.0)  # the three-quarter view
_FIELD_OF_VIEW = np.radians(30.0)
_FILL = 0.9  # fraction of the picture's smaller side the stage spans


def affine(points: np.ndarray, linear: np.ndarray, offset=0.0) -> np.ndarray:
    """(..., 3) row vectors ``p · linear + offset`` (einsum: numpy's matmul is slow on (n, 3) @ (3, 3))."""
    return np.einsum("...j,jk->...k", points, linear) + offset


def frame_camera(points: np.ndarray, up_axis: str, width: int, height: int):
    """World → camera rotation, eye and focal length framing ``points`` in a 3/4 view.

    Parameters
    ----------
    points : (n, 3) world positions to frame.
    up_axis : the stage's up axis token (``"Y"`` or ``"Z"``).
    width, height : picture size, pixels.

    Returns
    -------
    rotation : (3, 3) rows = camera right, up and forward (away from the eye) in world space.
    eye : (3,) the camera's position, world units.
    focal : focal length, pixels.
    """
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
    local = affine(points - eye, rotation.T)
    depth = np.maximum(local[:, 2], 1e-9 * radius)
    spread = max(np.abs(local[:, 0] / depth).max() / width, np.abs(local[:, 1] / depth).max() / height)
    focal = _FILL / 2 / max(spread, 1e-12)
    return rotation, eye, focal


def project(points: np.ndarray, rotation, eye, focal, width, height, near) -> np.ndarray:
    """(..., 3) world → (..., 3) pixel x, pixel y (row, down) and camera depth (clamped to ``near``)."""
    local = affine(points - eye, rotation.T)
    depth = np.maximum(local[..., 2], near)
    return np.stack([width / 2 + focal * local[..., 0] / depth,
                     height / 2 - focal * local[..., 1] / depth, depth], axis=-1)
