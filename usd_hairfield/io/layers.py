"""The output layers: the hair layer (``.hair.usdc``) and the groomed layer that sublayers it."""

from __future__ import annotations

import os
from pathlib import Path

from pxr import Sdf, Usd, UsdGeom

from ..errors import InputError, OutputError
from .atomic import atomic_path

#: Layer metadata carried from the input to both outputs, so the hair lands in the same units/axes.
CARRIED_METADATA = ("upAxis", "metersPerUnit", "startTimeCode", "endTimeCode", "timeCodesPerSecond",
                    "framesPerSecond", "defaultPrim")
#: The extensions a hair layer may have: formats every USD tool reads (SPEC §12).
LAYER_EXTENSIONS = (".usd", ".usda", ".usdc")
#: The groomed layer's documentation: how :mod:`.provenance` knows a layer usdhair wrote.
GROOMED_DOCUMENTATION = "usd_hairfield: the input with its generated hair layered over it"


def output_paths(input_path: str | os.PathLike, hair_layer: str | os.PathLike | None = None):
    """``(hair_layer, groomed_layer)`` for an input (SPEC §7).

    The hair layer defaults to ``<input stem>.hair.usdc`` beside the input; the groomed layer lies
    beside the hair layer, named like it with ``.hair.usdc`` (or just the extension) replaced by
    ``.groomed.usda``.
    """
    source = Path(input_path)
    hair = Path(hair_layer) if hair_layer else source.with_name(f"{source.stem}.hair.usdc")
    check_layer_name(hair)
    groomed = groomed_path(hair)
    resolved = {p.resolve() for p in (hair, groomed)}
    if source.resolve() in resolved:
        raise InputError("the output would overwrite the input; choose another -o", file=str(source))
    if hair.resolve() == groomed.resolve():
        raise InputError("the hair layer and the groomed layer would be the same file; "
                         "name the hair layer *.hair.usdc", file=str(hair))
    return hair, groomed


def groomed_path(hair: Path) -> Path:
    """The groomed layer beside a hair layer: ``.hair.usdc`` (or just the extension) → ``.groomed.usda``."""
    name = hair.name
    for suffix in (".hair.usdc", ".hair.usda", ".hair.usd"):
        if name.endswith(suffix):
            return hair.with_name(f"{name[: -len(suffix)]}.groomed.usda")
    return hair.with_name(f"{hair.stem}.groomed.usda")


def check_layer_name(hair: Path) -> None:
    """Refuse a hair layer that is a folder or has an extension USD tools would not load as a layer."""
    if hair.is_dir():
        raise OutputError("-o names a folder; name the hair layer file in it, e.g. "
                          f"{(hair / 'shot.hair.usdc').as_posix()}", file=str(hair))
    if hair.suffix not in LAYER_EXTENSIONS:
        raise OutputError(f"-o must name a {', '.join(LAYER_EXTENSIONS[:-1])} or {LAYER_EXTENSIONS[-1]} "
                          f"file, not {hair.suffix or 'a name without extension'}", file=str(hair))


def check_writable(path: Path) -> None:
    """Refuse at once, before any work, an output whose folder cannot be created or written."""
    folder = Path(path).resolve().parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write here: {folder} is not a writable folder", file=str(path))


def open_input(path: str | os.PathLike) -> Sdf.Layer:
    """Open the input layer; it is only ever read (all edits go to layers this package owns)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", file=str(path))
    try:
        layer = Sdf.Layer.FindOrOpen(str(path))
    except Exception as exc:  # pxr raises Tf.ErrorException with multi-line text
        raise InputError(f"not a readable USD file ({_first_line(exc)})", file=str(path)) from exc
    if layer is None:
        raise InputError("not a readable USD file", file=str(path))
    return layer


def open_stage(path: str | os.PathLike) -> Usd.Stage:
    """The composed stage of an input file (payloads loaded), with :func:`open_input`'s errors."""
    return Usd.Stage.Open(open_input(path), load=Usd.Stage.LoadAll)


def authoring_stage(input_layer: Sdf.Layer) -> tuple[Usd.Stage, Sdf.Layer]:
    """A stage composing a new, empty hair layer over the input, with the hair layer as edit target.

    Because the input's prims are defined underneath, authoring a hair prim writes ``def`` for it
    and only ``over`` for its ancestors.
    """
    hair = Sdf.Layer.CreateAnonymous("hair.usdc")
    root = Sdf.Layer.CreateAnonymous("groomed.usda")
    root.subLayerPaths.append(hair.identifier)
    root.subLayerPaths.append(input_layer.identifier)
    copy_metadata(input_layer, root)  # the composed stage reads upAxis/metersPerUnit from its root
    copy_metadata(input_layer, hair)
    stage = Usd.Stage.Open(root, load=Usd.Stage.LoadAll)
    stage.SetEditTarget(Usd.EditTarget(hair))
    return stage, hair


def copy_metadata(source: Sdf.Layer, target: Sdf.Layer) -> None:
    """Copy the layer metadata of :data:`CARRIED_METADATA` that ``source`` authors."""
    for key in CARRIED_METADATA:
        if source.pseudoRoot.HasInfo(key):
            target.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))


def save_layers(hair: Sdf.Layer, input_path: Path, hair_path: Path, groomed_path: Path) -> None:
    """Write the hair layer and the groomed layer, each atomically (hair first)."""
    with atomic_path(hair_path) as temporary:
        if not hair.Export(str(temporary)):
            raise OutputError("USD could not write the hair layer", file=str(hair_path))
    groomed = Sdf.Layer.CreateAnonymous("groomed.usda")
    copy_metadata(hair, groomed)
    groomed.subLayerPaths.append(_relative(hair_path, groomed_path.parent))
    groomed.subLayerPaths.append(_relative(input_path, groomed_path.parent))
    groomed.documentation = GROOMED_DOCUMENTATION
    with atomic_path(groomed_path) as temporary:
        if not groomed.Export(str(temporary)):
            raise OutputError("USD could not write the groomed layer", file=str(groomed_path))


def hair_xform_path(mesh_path: Sdf.Path, suffix: str) -> Sdf.Path:
    """The sibling Xform ``/A/B/Body_hair`` of a mesh ``/A/B/Body``."""
    return mesh_path.GetParentPath().AppendChild(mesh_path.name + suffix)


def copy_local_transform(source: UsdGeom.Xformable, target: UsdGeom.Xformable) -> None:
    """Give ``target`` the local transform of ``source``, op for op and sample for sample.

    Copying the ops themselves (rather than baked matrices) keeps the interpolation between time
    samples identical, so the hair never slides off an animated mesh between frames. Inverse ops
    fall back to one matrix per time sample.
    """
    ops = source.GetOrderedXformOps()
    target.SetResetXformStack(source.GetResetXformStack())
    if not ops:
        return
    if any(op.IsInverseOp() for op in ops):
        matrix = target.MakeMatrixXform()
        for time in source.GetTimeSamples() or [Usd.TimeCode.Default()]:
            matrix.Set(source.GetLocalTransformation(time), time)
        return
    copied = []
    for op in ops:
        suffix = ":".join(op.SplitName()[2:])
        new = target.AddXformOp(op.GetOpType(), op.GetPrecision(), suffix)
        attr = op.GetAttr()
        default = attr.Get(Usd.TimeCode.Default())
        if default is not None:
            new.Set(default)
        for time in attr.GetTimeSamples():
            new.Set(attr.Get(time), time)
        copied.append(new)
    target.SetXformOpOrder(copied, source.GetResetXformStack())


def _relative(path: Path, start: Path) -> str:
    relative = os.path.relpath(Path(path).resolve(), Path(start).resolve())
    relative = relative.replace(os.sep, "/")
    return relative if relative.startswith(".") else f"./{relative}"


def _first_line(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return text[-1].strip() if text else type(exc).__name__
