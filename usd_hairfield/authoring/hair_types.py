"""``set_hair_type``: a HairTypeAPI instance on a mesh and its fields, each checked against its rule."""

from __future__ import annotations

from pxr import Gf, Usd, Vt

from ..errors import InputError
from ..schema import rules, tokens
from .prims import checked_mesh, where

#: keyword of :func:`set_hair_type` → the rule of its field (``schema.rules.HAIR_TYPE``).
_BY_KEY = {rule.key: rule for rule in rules.HAIR_TYPE.values()}


def set_hair_type(mesh_prim: Usd.Prim, name: str, *, fraction: float | None = None,
                  length_mean: float | None = None, length_std_dev: float | None = None,
                  diameter_mean: float | None = None, diameter_std_dev: float | None = None,
                  bends: int | None = None, bends_max: int | None = None,
                  bend_angle: float | None = None, tip_taper: float | None = None,
                  droop: float | None = None, color=None, regions=None) -> Usd.Prim:
    """Apply ``HairTypeAPI:<name>`` to a mesh and author the given fields (None = leave as is).

    An instance named like a type of the preset overrides that type's authored fields; any other
    name adds a type (which then needs ``length_mean`` and ``diameter_mean``).

    Parameters
    ----------
    name : the type's name (``guard``, ``zigzag``, ...), a valid identifier.
    fraction : share of the hairs (>= 0; all types' fractions are normalised together).
    length_mean, length_std_dev : hair length distribution, mm.
    diameter_mean, diameter_std_dev : root diameter distribution, µm.
    bends, bends_max : fewest and most sharp bends, integers in 0..12.
    bend_angle : turn of each bend, degrees in 0..150.
    tip_taper : tip diameter / root diameter, 0..1.
    droop : degrees the hair curves back towards the skin from root to tip (>= 0).
    color : (r, g, b) display colour.
    regions : region names (substrings, case-insensitive) the type is limited to.

    Raises
    ------
    InputError
        The prim is not a Mesh, the name is not a valid instance name, or a value breaks its rule
        (nothing is authored then).
    """
    prim = mesh_prim
    checked_mesh(prim)
    can = prim.CanApplyAPI(tokens.HAIR_TYPE_API, name)
    if not can:
        raise InputError(f"cannot apply {tokens.HAIR_TYPE_API}:{name}: {can.whyNot}", prim=where(prim))
    given = dict(fraction=fraction, length_mean=length_mean, length_std_dev=length_std_dev,
                 diameter_mean=diameter_mean, diameter_std_dev=diameter_std_dev, bends=bends,
                 bends_max=bends_max, bend_angle=bend_angle, tip_taper=tip_taper, droop=droop,
                 color=color, regions=regions)
    values = {}
    for key, value in given.items():
        if value is not None:
            rule = _BY_KEY[key]
            attr = tokens.hair_type_attr(name, rule.name)
            values[attr] = rule.check(value, attr, prim=where(prim))
    color_attr = tokens.hair_type_attr(name, tokens.HAIR_TYPE_COLOR)
    if color_attr in values:
        values[color_attr] = Gf.Vec3f(*values[color_attr])
    regions_attr = tokens.hair_type_attr(name, tokens.TYPE_REGIONS)
    if regions_attr in values:
        values[regions_attr] = Vt.StringArray(list(values[regions_attr]))
    prim.ApplyAPI(tokens.HAIR_TYPE_API, name)
    for attr_name, value in values.items():
        prim.GetAttribute(attr_name).Set(value)
    return prim
