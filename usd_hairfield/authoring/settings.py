"""``apply_hair_field``: HairFieldAPI on a mesh and its settings, each checked against its rule."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from ..errors import ConstraintError, InputError
from ..schema import rules, tokens
from .prims import check_values, checked_mesh, where, with_hair_field, write_primvar


def apply_hair_field(mesh_prim: Usd.Prim, *, preset: str | None = None, count: int | None = None,
                     seed: int | None = None, edge_weight: float | None = None,
                     comb_weight: float | None = None,
                     lift_angle: float | None = None, length_scale: float | None = None,
                     region_blend: float | None = None, gravity: float | None = None,
                     bake_direction_map: bool | None = None,
                     direction_map_resolution: int | None = None, root_pattern: str | None = None,
                     proxy_hairs: int | None = None, density: float | None = None,
                     density_map: str | None = None) -> Usd.Prim:
    """Apply ``HairFieldAPI`` to a mesh and author the settings that are given (None = leave as is).

    Parameters
    ----------
    mesh_prim : a ``Mesh`` prim.
    preset : one of the schema's ``hairfield:preset`` tokens (``mouse``, ``grass``).
    count : total number of hairs, 0 = density × area.
    seed : seed of all randomness, in 0..2147483647.
    edge_weight : default weight W of edge constraints (dimensionless, >= 0).
    comb_weight : weight of comb strokes per unit length (dimensionless, >= 0).
    lift_angle : angle between skin and the first segment of a hair, degrees in (0, 90].
    length_scale : factor on every hair length (> 0).
    region_blend : width of density blending across region borders, scene units (>= 0).
    gravity : how far long hair hangs towards −upAxis, 0 (none) to 1 (it hangs).
    bake_direction_map, direction_map_resolution : bake the direction map, its size in texels.
    root_pattern : how roots are placed, ``blueNoise`` or ``follicles`` (reaction–diffusion waves).
    proxy_hairs : hairs in the viewport proxy, at most (0 = no proxy; SPEC §13).
    density : hairs/mm², authored as a constant ``primvars:hairfield:density``.
    density_map : asset path of a painted density map.

    Returns
    -------
    The prim.

    Raises
    ------
    InputError
        The prim is not a Mesh, or a value breaks its rule (``schema.rules.FIELD_SETTINGS``);
        nothing is authored then.
    """
    prim = mesh_prim
    checked_mesh(prim)
    given = dict(preset=preset, count=count, seed=seed, edge_weight=edge_weight, comb_weight=comb_weight,
                 lift_angle=lift_angle, length_scale=length_scale, region_blend=region_blend, gravity=gravity,
                 bake_direction_map=bake_direction_map, direction_map_resolution=direction_map_resolution,
                 root_pattern=root_pattern, proxy_hairs=proxy_hairs)
    values = {rules.FIELD_SETTINGS[key].name: rules.FIELD_SETTINGS[key].check(value, prim=where(prim))
              for key, value in given.items() if value is not None}
    if density is not None:
        try:
            density = np.array([float(density)])
        except (TypeError, ValueError):
            raise ConstraintError(f"{tokens.DENSITY_PRIMVAR} must be a number of hairs/mm², not "
                                  f"{density!r}", prim=where(prim)) from None
        check_values(tokens.DENSITY_PRIMVAR, density, where(prim))
    if density_map is not None:
        if not (isinstance(density_map, str) and density_map):
            raise InputError(f"{tokens.DENSITY_MAP} must be a non-empty asset path, not {density_map!r}",
                             prim=where(prim))
        values[tokens.DENSITY_MAP] = Sdf.AssetPath(density_map)
    with_hair_field(prim)
    for name, value in values.items():
        prim.GetAttribute(name).Set(value)
    if density is not None:
        write_primvar(prim, tokens.DENSITY_PRIMVAR, density, UsdGeom.Tokens.constant)
    return prim
