"""One mesh's hair prim (SPEC §5): the sibling Xform, its curves, guides and direction map.

The stages hand over what they computed for a mesh as a :class:`MeshHair`; :func:`author_hair`
writes it into the hair layer (the stage's edit target) and says what it wrote. Nothing here
computes hair: the coats arrive already grown, chunk by chunk.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..field import FieldConstraints, TangentField
from ..mesh.read import MeshInput
from ..schema import tokens
from . import layers
from .curves import define_curves
from .guides import define_guides, field_guides
from .map_formats import MAPS_FOLDER, direction_map_name
from .posed_curves import mesh_poses, pose_curves

#: Coats above this many hairs are split into curves_0000, curves_0001, … (SPEC §5).
CHUNK_HAIRS = 1_000_000


def chunk_ranges(count: int, chunk: int | None = None) -> list[tuple[str, int, int]]:
    """``(prim name, start, stop)`` of every curves prim: ``curves``, or ``curves_0000``, … when large."""
    chunk = CHUNK_HAIRS if chunk is None else chunk
    if count <= chunk:
        return [(tokens.CURVES, 0, count)]
    starts = range(0, count, chunk)
    return [(tokens.CURVES_CHUNK.format(i), s, min(s + chunk, count)) for i, s in enumerate(starts)]


@dataclass(frozen=True)
class DirectionMapRequest:
    """Where and how to bake a mesh's direction map: ``textures/`` in ``folder`` (the hair layer's)."""

    folder: Path
    file_format: str = "exr"
    make_tx: bool = False


@dataclass(frozen=True, eq=False)
class MeshHair:
    """What the stages computed for one mesh, ready to author.

    Attributes
    ----------
    source : the mesh as read (prim path, rest pose, UVs, time samples, parameters).
    constraints : its field constraints (drawn by the guides).
    tangent_field : the solved field, or None (``--method wind``: no guides, no map).
    chunks : ``(curves prim name, groom.Coat)`` in the order of :func:`chunk_ranges`; grown lazily,
        so that only one chunk is in memory at a time.
    direction_map : bake the mesh's direction map so, or None for none.
    comb_paths : the comb strokes laid on the skin, (k, 3) polylines (drawn by the guides).
    """

    source: MeshInput
    constraints: FieldConstraints
    tangent_field: TangentField | None
    chunks: Iterable
    direction_map: DirectionMapRequest | None = None
    comb_paths: tuple = ()


@dataclass(frozen=True)
class AuthoredHair:
    """What :func:`author_hair` wrote for one mesh.

    Attributes
    ----------
    xform_path : the hair Xform's prim path.
    hairs_per_type : hair type name → hairs.
    direction_map : the map file written, or None.
    new_files : files that did not exist before (removed by the caller if the run fails later).
    warnings : why something asked for was not written (the hair is grown all the same).
    """

    xform_path: str
    hairs_per_type: dict
    direction_map: str | None = None
    new_files: tuple[Path, ...] = ()
    warnings: tuple[str, ...] = ()


def author_hair(stage: Usd.Stage, hair: MeshHair) -> AuthoredHair:
    """Author one mesh's hair Xform, curves (chunk by chunk), guides, output relationship and map.

    The Xform is the mesh's sibling and copies its local transform, so the mesh-local curves sit
    on the skin; a deforming mesh's curves get their points on every time sample.
    """
    source = hair.source
    prim = stage.GetPrimAtPath(source.prim_path)
    xform_path = layers.hair_xform_path(prim.GetPath(), tokens.HAIR_SUFFIX)
    poses = mesh_poses(prim, source)
    hairs_per_type: dict = {}
    hair_xform = UsdGeom.Xform.Define(stage, xform_path)
    layers.copy_local_transform(UsdGeom.Xformable(prim), hair_xform)
    for name, coat in hair.chunks:
        curves = define_curves(stage, str(xform_path.AppendChild(name)), coat, source.mesh,
                               st=source.st, animated=bool(poses))
        pose_curves(curves, coat, source.mesh, poses)
        for type_name, n in zip(coat.type_names, np.bincount(coat.type_id,
                                                             minlength=len(coat.type_names))):
            hairs_per_type[type_name] = hairs_per_type.get(type_name, 0) + int(n)
    if hair.tangent_field is not None:
        guides = field_guides(source.mesh, hair.tangent_field.vertex_vectors,
                              hair.tangent_field.vertex_normals, hair.constraints, hair.comb_paths)
        define_guides(stage, str(xform_path.AppendChild(tokens.GUIDES)), guides)
    prim.CreateRelationship(tokens.OUTPUT, custom=False).SetTargets([xform_path])
    authored = AuthoredHair(str(xform_path), hairs_per_type)
    if hair.direction_map is not None:
        authored = _bake_map(prim, source, hair.tangent_field, hair.direction_map, authored)
    return authored


def _bake_map(prim: Usd.Prim, source: MeshInput, tangent_field, request: DirectionMapRequest,
              authored: AuthoredHair) -> AuthoredHair:
    """Bake the mesh's direction map under ``textures/`` and author its asset on the mesh."""
    why_not = None
    if source.st is None:
        why_not = "it has no primvars:st"
    elif tangent_field is None:
        why_not = "--method wind has no field to bake"
    if why_not:
        message = f"{source.prim_path}: no direction map baked because {why_not} (the hair is still grown)"
        return replace(authored, warnings=(message,))
    from .maps import bake_direction_map  # OpenImageIO loads only when a map is baked

    relative = f"{MAPS_FOLDER}/{direction_map_name(source.prim_path, request.file_format)}"
    target = request.folder / relative
    tx = target.with_suffix(".tx")
    existed = {path: path.exists() for path in (target, tx)}
    written = bake_direction_map(source.mesh, source.st, tangent_field, target,
                                 resolution=source.params.direction_map_resolution,
                                 file_format=request.file_format, make_tx=request.make_tx)
    new_files = tuple(path for path, was in existed.items() if not was and path.exists())
    prim.CreateAttribute(tokens.DIRECTION_MAP, Sdf.ValueTypeNames.Asset, custom=False).Set(
        Sdf.AssetPath(f"./{relative}"))
    return replace(authored, direction_map=str(written), new_files=new_files)
