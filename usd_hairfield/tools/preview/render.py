"""``render_preview``: open a stage, pick the time, and run the preview's steps to a picture file."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom

from ...errors import InputError
from ...io.layers import open_stage
from .camera import AZIMUTH, ELEVATION, frame_camera, usd_camera
from .scene import COLOR_MODES, collect_scene
from .shade import shade_scene
from .write import write_picture


def render_preview(path: str | os.PathLike, output_png: str | os.PathLike, *, color_by: str = "type",
                   width: int = 800, height: int = 600, frame: float | None = None,
                   guides: bool = False, azimuth: float | None = None, elevation: float | None = None,
                   camera: str | None = None) -> Path:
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
    guides : draw the guide curves (``purpose = "guide"``: the field arrows) instead of the hair;
        ``color_by`` applies to them too (``direction``: each guide's first segment, the arrow's).
    azimuth, elevation : degrees of a view framing the stage's bounds (default 40 and 25: three
        quarters from the front-right, above); azimuth turns about the up axis, 0 = from the front.
    camera : path of a ``UsdGeom.Camera`` prim to look through instead (its horizontal aperture
        fills the width); not with ``azimuth`` or ``elevation``.

    Returns
    -------
    The path of the written picture.

    Raises
    ------
    InputError
        The file cannot be opened, ``color_by`` is unknown, the camera is none or is given with
        angles, or the stage has no mesh and no curve.
    OutputError
        OpenImageIO could not write the picture.
    """
    if color_by not in COLOR_MODES:
        raise InputError(f"color_by must be one of {', '.join(COLOR_MODES)}, not {color_by!r}")
    if width < 1 or height < 1:
        raise InputError(f"picture size must be positive, not {width} × {height}")
    if camera is not None and (azimuth is not None or elevation is not None):
        raise InputError("give either camera or azimuth/elevation, not both")
    path = str(path)
    stage = open_stage(path)
    if frame is not None:
        time = Usd.TimeCode(frame)
    elif stage.HasAuthoredTimeCodeRange():
        time = Usd.TimeCode(stage.GetStartTimeCode())
    else:
        time = Usd.TimeCode.Default()
    scene = collect_scene(stage, time, color_by, guides)
    if len(scene.triangle_points) == 0 and len(scene.curve_counts) == 0:
        raise InputError("nothing to preview: no visible Mesh or BasisCurves with points", file=path)
    if camera is not None:
        try:
            view = usd_camera(stage, camera, time, width)
        except InputError as exc:
            raise exc.located(file=path)
    else:
        every_point = np.concatenate([scene.triangle_points.reshape(-1, 3), scene.curve_points])
        view = frame_camera(every_point, UsdGeom.GetStageUpAxis(stage), width, height,
                            AZIMUTH if azimuth is None else azimuth, ELEVATION if elevation is None else elevation)
    picture = shade_scene(scene, width, height, view)
    return write_picture(picture, output_png)
