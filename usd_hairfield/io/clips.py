"""Moving hair as USD value clips (SPEC §10): one ``.usdc`` per frame in ``<hair layer stem>.clips/``.

The hair layer keeps what does not move and, on every clipped curves prim, the clip metadata: a
template (``./shot.hair.clips/shot.hair.####.usdc`` from the first to the last frame) when the frames
are whole numbers at a regular stride, else explicit clips; and a manifest naming the clipped
attributes. It holds no ``points`` or ``extent`` opinion of its own there (it would hide the clips),
so its size does not grow with the frame count and its bytes do not depend on which frames were
computed. Every path is relative to the layer it is written in; nothing run-specific is written.

A clip holds one time sample, its frame's; between frames USD interpolates the clips' samples
linearly, as it does the mesh's own points.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, Vt

from ..errors import OutputError
from .atomic import atomic_path

#: Digits of the frame number in a clip file's name (``####`` in the template).
FRAME_DIGITS = 4
MANIFEST = "manifest.usda"
#: The attributes the clips carry.
CLIPPED = (("points", Sdf.ValueTypeNames.Point3fArray), ("extent", Sdf.ValueTypeNames.Float3Array))


def clips_folder(hair_path: Path) -> Path:
    """``shot.hair.usdc`` → ``shot.hair.clips`` beside it."""
    return Path(hair_path).with_name(Path(hair_path).stem + ".clips")


def _is_template(times) -> bool:
    times = np.asarray(times, dtype=np.float64)
    if len(times) < 2 or not np.all(times == np.round(times)) or times.min() < 0:
        return False
    return bool(np.all(np.diff(times) == times[1] - times[0]))


def clip_file_name(hair_path: Path, frame: float) -> str:
    """The clip file of ``frame``: ``shot.hair.0012.usdc`` (``shot.hair.12.500.usdc`` off whole frames)."""
    stem = Path(hair_path).stem
    number = f"{int(frame):0{FRAME_DIGITS}d}" if float(frame).is_integer() and frame >= 0 else f"{frame:.3f}"
    return f"{stem}.{number}.usdc"


def author_clip_metadata(prim: Usd.Prim, hair_path: Path, times) -> None:
    """Author the clip set on one clipped curves prim (the stage's edit target is the hair layer).

    ``times`` are all the frames of the mesh, whichever of them this run computes.
    """
    folder = f"./{clips_folder(hair_path).name}"
    clips = Usd.ClipsAPI(prim)
    clips.SetClipPrimPath(str(prim.GetPath()))
    clips.SetClipManifestAssetPath(Sdf.AssetPath(f"{folder}/{MANIFEST}"))
    times = [float(t) for t in times]
    if _is_template(times):
        clips.SetClipTemplateAssetPath(f"{folder}/{Path(hair_path).stem}.{'#' * FRAME_DIGITS}.usdc")
        clips.SetClipTemplateStartTime(times[0])
        clips.SetClipTemplateEndTime(times[-1])
        clips.SetClipTemplateStride(times[1] - times[0])
        return
    clips.SetClipAssetPaths([Sdf.AssetPath(f"{folder}/{clip_file_name(hair_path, t)}") for t in times])
    clips.SetClipActive([(t, i) for i, t in enumerate(times)])
    clips.SetClipTimes([(t, t) for t in times])


def write_manifest(hair_path: Path, prim_paths: list[str]) -> Path:
    """The clip manifest: every clipped prim with the attributes the clips carry (no values)."""
    layer = Sdf.Layer.CreateAnonymous("manifest.usda")
    for path in sorted(prim_paths):
        spec = Sdf.CreatePrimInLayer(layer, path)
        for name, type_name in CLIPPED:
            Sdf.AttributeSpec(spec, name, type_name, Sdf.VariabilityVarying)
    return _export(layer, clips_folder(hair_path) / MANIFEST)


def write_clip(hair_path: Path, frame: float, posed: list) -> Path:
    """Write one frame's clip file (atomically).

    Parameters
    ----------
    posed : ``(prim path, points (P, 3) float32, extent (2, 3) float32)`` of every clipped prim.
    """
    layer = Sdf.Layer.CreateAnonymous("clip.usdc")
    for path, points, extent in sorted(posed, key=lambda item: item[0]):
        spec = Sdf.CreatePrimInLayer(layer, path)
        for (name, type_name), value in zip(CLIPPED, (points, extent)):
            attr = Sdf.AttributeSpec(spec, name, type_name, Sdf.VariabilityVarying)
            layer.SetTimeSample(attr.path, float(frame),
                                Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(value, dtype=np.float32)))
    return _export(layer, clips_folder(hair_path) / clip_file_name(hair_path, frame))


def _export(layer: Sdf.Layer, target: Path) -> Path:
    with atomic_path(target) as temporary:
        if not layer.Export(str(temporary)):
            raise OutputError("USD could not write the clip layer", file=str(target))
    return target
