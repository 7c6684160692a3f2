"""One mesh's hair prim (SPEC §5): the sibling Xform, its curves, guides and direction map.

The stages hand over what they computed for a mesh as a :class:`MeshHair`; :func:`author_hair`
writes it into the hair layer (the stage's edit target) and says what it wrote. Nothing here
computes hair: the coats arrive already grown, chunk by chunk.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Protocol

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..field import FieldConstraints, TangentField
from ..mesh.read import MeshInput
from ..schema import tokens
from . import layers
from .curves import define_curves
from .guides import define_guides, field_guides
from .map_formats import MAPS_FOLDER, UDIM_PATTERN, direction_map_name
from .udim import FIRST_TILE, faces_text, tile_layout

#: Coats above this many hairs are split into curves_0000, curves_0001, … (SPEC §5).
CHUNK_HAIRS = 1_000_000


def chunk_ranges(count: int, chunk: int | None = None) -> list[tuple[str, int, int]]:
    """``(prim name, start, stop)`` of every curves prim: ``curves``, or ``curves_0000``, … when large."""
    chunk = CHUNK_HAIRS if chunk is None else chunk
    if count <= chunk:
        return [(tokens.CURVES, 0, count)]
    starts = range(0, count, chunk)
    return [(tokens.CURVES_CHUNK.format(i), s, min(s + chunk, count)) for i, s in enumerate(starts)]


class CurvesMotion(Protocol):
    """How a mesh's hair moves (``pipeline.motion.Motion``): bound to its rig, clipped or static."""

    def animated(self, source: MeshInput) -> bool:
        """Whether the hair's points are authored per frame (or by clips), not once."""

    def add_curves(self, prim: Usd.Prim, source: MeshInput, curves: UsdGeom.BasisCurves, coat) -> None:
        """Bind, clip or pose one curves prim just defined for ``coat``."""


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
    proxy : None for no viewport proxy, else a function giving it (a ``groom.Coat`` of some of the
        same hairs, widths scaled) once every chunk has been written: it is gathered from them.
    comb_paths : the comb strokes laid on the skin, (k, 3) polylines (drawn by the guides).
    """

    source: MeshInput
    constraints: FieldConstraints
    tangent_field: TangentField | None
    chunks: Iterable
    direction_map: DirectionMapRequest | None = None
    proxy: Callable[[], object] | None = None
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


def author_hair(stage: Usd.Stage, hair: MeshHair, motion: CurvesMotion) -> AuthoredHair:
    """Author one mesh's hair Xform, curves (chunk by chunk), proxy, guides, output relationship and map.

    The Xform is the mesh's sibling and copies its local transform, so the mesh-local curves sit
    on the skin; ``motion`` binds each curves prim to the mesh's rig, or gives it its frames. With
    a proxy, every curves prim has ``purpose = render`` and ``proxyPrim`` targeting ``curves_proxy``
    (``purpose = proxy``), which is authored and moved like them.
    """
    source = hair.source
    prim = stage.GetPrimAtPath(source.prim_path)
    xform_path = layers.hair_xform_path(prim.GetPath(), tokens.HAIR_SUFFIX)
    hairs_per_type: dict = {}
    hair_xform = UsdGeom.Xform.Define(stage, xform_path)
    layers.copy_local_transform(UsdGeom.Xformable(prim), hair_xform)
    proxy_path = xform_path.AppendChild(tokens.PROXY_CURVES) if hair.proxy is not None else None
    for name, coat in hair.chunks:
        curves = _hair_curves(prim, xform_path.AppendChild(name), coat, source, motion)
        if proxy_path is not None:
            curves.CreatePurposeAttr(UsdGeom.Tokens.render)
            curves.CreateProxyPrimRel().SetTargets([proxy_path])
        for type_name, n in zip(coat.type_names, np.bincount(coat.type_id,
                                                             minlength=len(coat.type_names))):
            hairs_per_type[type_name] = hairs_per_type.get(type_name, 0) + int(n)
        del coat, curves                                # before the next chunk grows
    if proxy_path is not None:
        _hair_curves(prim, proxy_path, hair.proxy(), source, motion).CreatePurposeAttr(UsdGeom.Tokens.proxy)
    if hair.tangent_field is not None:
        guides = field_guides(source.mesh, hair.tangent_field.vertex_vectors,
                              hair.tangent_field.vertex_normals, hair.constraints, hair.comb_paths)
        define_guides(stage, str(xform_path.AppendChild(tokens.GUIDES)), guides)
    prim.CreateRelationship(tokens.OUTPUT, custom=False).SetTargets([xform_path])
    authored = AuthoredHair(str(xform_path), hairs_per_type)
    if hair.direction_map is not None:
        authored = _bake_map(prim, source, hair.tangent_field, hair.direction_map, authored)
    return authored


def _hair_curves(prim: Usd.Prim, path: Sdf.Path, coat, source: MeshInput,
                 motion: CurvesMotion) -> UsdGeom.BasisCurves:
    """One curves prim of the mesh's hair (a chunk or the proxy), bound, clipped or posed by ``motion``."""
    curves = define_curves(prim.GetStage(), str(path), coat, source.mesh, st=source.st,
                           animated=motion.animated(source))
    motion.add_curves(prim, source, curves, coat)
    return curves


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

    layout = tile_layout(source.mesh, source.st)
    tiles = layout.tiles if layout.is_udim else (None,)
    folder = request.folder / MAPS_FOLDER
    targets = {tile: folder / direction_map_name(source.prim_path, request.file_format, tile)
               for tile in tiles}
    existed = {path: path.exists() for target in targets.values()
               for path in (target, target.with_suffix(".tx"))}
    try:
        for tile, target in targets.items():
            bake_direction_map(source.mesh, layout.tile_st(source.st, tile or FIRST_TILE), tangent_field,
                               target, resolution=source.params.direction_map_resolution,
                               file_format=request.file_format, make_tx=request.make_tx)
    except BaseException:  # a tile that fails leaves none of the mesh's new maps behind
        for path, was in existed.items():
            if not was:
                path.unlink(missing_ok=True)
        raise
    new_files = tuple(path for path, was in existed.items() if not was and path.exists())
    name = direction_map_name(source.prim_path, request.file_format, UDIM_PATTERN if layout.is_udim else None)
    prim.CreateAttribute(tokens.DIRECTION_MAP, Sdf.ValueTypeNames.Asset, custom=False).Set(
        Sdf.AssetPath(f"./{MAPS_FOLDER}/{name}"))
    return replace(authored, direction_map=str(folder / name), new_files=new_files,
                   warnings=authored.warnings + _tile_warnings(source.prim_path, layout))


def _tile_warnings(mesh_path: str, layout) -> tuple[str, ...]:
    """What a user should know about faces that straddle UDIM tiles or lie outside them."""
    warnings = []
    if len(layout.straddling):
        warnings.append(f"{mesh_path}: {faces_text(layout.straddling)} of primvars:st straddle two UDIM "
                        f"tiles; each is baked into the tile of its UV centroid")
    if len(layout.outside):
        warnings.append(f"{mesh_path}: {faces_text(layout.outside)} of primvars:st lie outside the UDIM "
                        f"tiles (u in 0..10, v >= 0); their direction is not baked")
    return tuple(warnings)
