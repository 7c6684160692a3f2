"""``render_preview``: open a stage, pick the time, and run the preview's steps to a picture file."""

from __future__ import annotations

import os
from pathlib import Path

from pxr import Usd, UsdGeom

from ...errors import InputError
from ...io.layers import open_stage
from .scene import COLOR_MODES, collect_scene
from .shade import shade_scene
from .write import write_picture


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
    scene = collect_scene(stage, time, color_by, guides)
    if len(scene.triangle_points) == 0 and len(scene.curve_counts) == 0:
        raise InputError("nothing to preview: no visible Mesh or BasisCurves with points", file=path)
    picture = shade_scene(scene, width, height, UsdGeom.GetStageUpAxis(stage))
    return write_picture(picture, output_png)
