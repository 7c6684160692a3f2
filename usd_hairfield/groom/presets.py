"""Built-in coats: hair types, their shares, size distributions and shapes.

Sources
-------
[C66]  J. H. Claxton, "The hair follicle group in mice", Anat. Rec. 154(2):195–207, 1966 — the shares
       of the four pelage types, as cited by Bong & Bangay.
[C67]  J. H. Claxton, "The initiation and development of the hair follicle population in tabby mice",
       Genet. Res. 10(2):161–171, 1967 — regional follicle densities, as cited by Bong & Bangay.
[D26]  F. W. Dry, "The coat of the mouse (Mus musculus)", J. Genet. 16:287–340, 1926 — the four types,
       their relative lengths (guard > awl ≈ auchene > zigzag) and zigzag kink counts.
[S07]  T. Schlake, "Determination of hair structure and shape", Semin. Cell Dev. Biol. 18(2):267–273,
       2007 — shapes (auchene one bend, zigzag three to four alternating bends of roughly 90°) and the
       diameter ranking guard > awl > auchene > zigzag.
[DM09] O. Duverger, M. I. Morasso, "Epidermal patterning and induction of different hair types during
       mouse embryonic development", Birth Defects Res. C 87(3):263–272, 2009 — the same classification
       and the whisker (vibrissa) follicles of the mystacial pad.
[IW75] L. Ibrahim, E. A. Wright, "The growth of rats and mice vibrissae under normal and some abnormal
       conditions", J. Embryol. Exp. Morph. 33(4):831–844, 1975 — vibrissa lengths.

Numbers marked *estimate* are ours: read off the ranges and figures those papers report for the
dorsal coat of adult (6–8 week) mice, rounded, and not measured values. Standard deviations are all
estimates. Bend and droop angles and tip tapers are shape choices within what [S07] shows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ..errors import ConstraintError
from ..schema import rules, tokens

#: Regional hair densities of the mouse in hairs/mm² [C67] (neck, shoulder, back, legs, belly), as
#: the paper uses them; the mouse example assigns them to its region subsets.
MOUSE_REGION_DENSITY = MappingProxyType(
    {"neck": 73.8, "shoulder": 69.6, "back": 63.2, "legs": 61.5, "belly": 59.6})

@dataclass(frozen=True)
class HairType:
    """One hair type and the distributions its hairs are drawn from.

    Attributes
    ----------
    name : the type's name (the ``HairTypeAPI`` instance name).
    fraction : share of the hairs; for a region-restricted type, its share of the hairs in its regions.
    length_mean, length_std_dev : mm.
    diameter_mean, diameter_std_dev : µm, at the root.
    bends : fewest sharp bends; ``bends_max`` : most (drawn uniformly per hair in between).
    bend_angle : degrees each bend turns the hair by.
    tip_taper : ``tipTaper``, tip diameter / root diameter (1 = no taper, 0 = a sharp tip); the
        width at arc-length fraction s is ``diameter · (1 − (1 − tip_taper) · s²)``.
    droop : degrees the hair's gentle curve turns it towards the skin from root to tip.
    color : (3,) display colour.
    regions : substrings of region names (case-insensitive) this type is limited to; empty = anywhere.
    """

    name: str
    fraction: float
    length_mean: float
    length_std_dev: float
    diameter_mean: float
    diameter_std_dev: float
    bends: int = 0
    bends_max: int = 0
    bend_angle: float = 0.0
    tip_taper: float = 0.2
    droop: float = 0.0
    color: tuple = (0.8, 0.8, 0.8)
    regions: tuple = ()


#: ``HairTypeAPI`` field names (``hairtype:<name>:<field>``) → :class:`HairType` attribute.
TYPE_FIELDS = MappingProxyType({field: rule.key for field, rule in rules.HAIR_TYPE.items()})
#: :class:`HairType` attribute → its rule.
_RULES = {rule.key: rule for rule in rules.HAIR_TYPE.values()}

#: Region names that take the mouse's whiskers (substrings, case-insensitive).
WHISKER_REGIONS = ("snout", "muzzle", "whisker", "mystac")

MOUSE = (
    # shares [C66]; lengths after [D26] (estimate); diameters ranked as [S07] (estimate).
    HairType("guard", 0.023, 10.0, 1.0, 40.0, 5.0, droop=10.0, tip_taper=0.15,
             color=(0.85, 0.20, 0.15)),
    HairType("awl", 0.244, 7.5, 0.8, 30.0, 4.0, droop=8.0, tip_taper=0.2,
             color=(0.95, 0.65, 0.20)),
    # one sharp bend [S07]; real bends are close to 90°, 70° keeps the tip from pointing backwards.
    HairType("auchene", 0.019, 7.0, 0.8, 22.0, 3.0, bends=1, bends_max=1, bend_angle=70.0, droop=5.0,
             tip_taper=0.2, color=(0.30, 0.70, 0.30)),
    # three to four alternating bends [D26, S07]; thinnest type [S07]; 12 µm is an estimate.
    HairType("zigzag", 0.715, 5.5, 0.6, 12.0, 2.0, bends=3, bends_max=4, bend_angle=70.0, droop=5.0,
             tip_taper=0.3, color=(0.30, 0.50, 0.90)),
    # mystacial whiskers [DM09]: 5–30 mm long [IW75] (mean, spread estimates); 80 µm at the base and
    # 2 % of the pad's hairs (about 30 whiskers on a pad of ~25 mm² at ~60 hairs/mm²) are estimates.
    HairType("vibrissa", 0.02, 15.0, 6.0, 80.0, 20.0, droop=15.0, tip_taper=0.05,
             color=(0.95, 0.95, 0.95), regions=WHISKER_REGIONS),
)

GRASS = (
    # Turf grass: blades 2–4 mm wide, 40–80 mm long when kept (estimates for Lolium/Poa lawns).
    HairType("blade", 0.80, 60.0, 15.0, 3000.0, 700.0, droop=35.0, tip_taper=0.1,
             color=(0.25, 0.60, 0.15)),
    HairType("fine", 0.15, 40.0, 10.0, 1200.0, 300.0, droop=25.0, tip_taper=0.1,
             color=(0.45, 0.75, 0.25)),
    # flowering stems stand taller and straighter (estimate).
    HairType("stem", 0.05, 110.0, 20.0, 1500.0, 300.0, droop=10.0, tip_taper=0.7,
             color=(0.80, 0.75, 0.35)),
)

#: preset name → (types, default density in hairs/mm²). The mouse's default is its back [C67]; grass
#: has about 30,000 shoots per m² (estimate for a lawn).
PRESETS = MappingProxyType({tokens.PRESET_MOUSE: (MOUSE, 63.2), tokens.PRESET_GRASS: (GRASS, 0.03)})
assert tuple(PRESETS) == tokens.PRESET_TOKENS


def preset_density(preset: str) -> float:
    """The preset's density in hairs/mm² where no region or primvar sets one."""
    return _preset(preset)[1]


def resolve_types(preset: str, overrides: Mapping[str, Mapping[str, object]] = MappingProxyType({})
                  ) -> tuple[HairType, ...]:
    """The preset's types with ``HairTypeAPI`` overrides applied and additions appended.

    Raises
    ------
    ConstraintError
        Unknown preset or field, a new type without ``lengthMean``/``diameterMean``, a value out of
        range, or no hair type left to grow outside restricted regions.
    """
    types = {t.name: t for t in _preset(preset)[0]}
    for name, values in overrides.items():
        unknown = sorted(set(values) - set(TYPE_FIELDS))
        if unknown:
            raise ConstraintError(f"{tokens.HAIR_TYPE_API}:{name} has unknown field(s) {', '.join(unknown)} "
                                  f"(known: {', '.join(TYPE_FIELDS)})")
        changes = {TYPE_FIELDS[key]: _convert(TYPE_FIELDS[key], rules.HAIR_TYPE[key].check(
            value, tokens.hair_type_attr(name, key))) for key, value in values.items()}
        if name in types:
            # A new bend count is the count, unless a range is asked for as well.
            if "bends" in changes and "bends_max" not in changes:
                changes["bends_max"] = changes["bends"]
            types[name] = replace(types[name], **changes)
        else:
            if "length_mean" not in changes or "diameter_mean" not in changes:
                raise ConstraintError(f"{tokens.HAIR_TYPE_API}:{name} is a new hair type: it needs "
                                      f"{tokens.TYPE_LENGTH_MEAN} and {tokens.TYPE_DIAMETER_MEAN}")
            changes.setdefault("length_std_dev", 0.1 * changes["length_mean"])
            changes.setdefault("diameter_std_dev", 0.1 * changes["diameter_mean"])
            changes.setdefault("fraction", 0.0)
            changes.setdefault("color", _color_of(name))
            types[name] = HairType(name=name, **changes)
    result = tuple(_checked(_with_bends_max(t)) for t in types.values())
    if sum(t.fraction for t in result if not t.regions) <= 0.0:
        raise ConstraintError("no hair type with a positive fraction grows outside restricted regions")
    return result


def straight_type(types: tuple[HairType, ...]) -> HairType:
    """The control experiment's single straight type: the unrestricted types' share-weighted mean size."""
    free = [t for t in types if not t.regions and t.fraction > 0]
    share = np.array([t.fraction for t in free]) / sum(t.fraction for t in free)
    mean = {attr: float(share @ [getattr(t, attr) for t in free])
            for attr in ("length_mean", "length_std_dev", "diameter_mean", "diameter_std_dev", "tip_taper")}
    return HairType("straight", 1.0, color=(0.7, 0.7, 0.7), **mean)


def _preset(preset: str):
    try:
        return PRESETS[preset]
    except KeyError:
        rules.FIELD_SETTINGS["preset"].check(preset)
        raise


def _convert(attr: str, value):
    """A checked field value as :class:`HairType` holds it: region names split and lower-cased."""
    if attr == "regions":
        return tuple(n.lower() for names in value for n in names.replace(",", " ").split())
    return value


def _with_bends_max(t: HairType) -> HairType:
    return t if t.bends_max >= t.bends else replace(t, bends_max=t.bends)


def _checked(t: HairType) -> HairType:
    """``t`` if every field keeps its rule (``schema.rules.HAIR_TYPE``), else the first problem raised."""
    for attr, rule in _RULES.items():
        rule.check(getattr(t, attr), tokens.hair_type_attr(t.name, rule.name))
    return t


def _color_of(name: str) -> tuple:
    """A stable display colour for a type the preset does not know."""
    h = (sum(ord(c) * 131 ** i for i, c in enumerate(name)) % 360) / 60.0
    x = 1.0 - abs(h % 2.0 - 1.0)
    rgb = [(1, x, 0), (x, 1, 0), (0, 1, x), (0, x, 1), (x, 0, 1), (1, 0, x)][int(h) % 6]
    return tuple(0.25 + 0.7 * c for c in rgb)

