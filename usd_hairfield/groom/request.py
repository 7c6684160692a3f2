"""What the groom stage is asked for: plain values read from the USD stage by the pipeline.

Every number here is already converted to the units the groom stage works in: lengths in scene
units, densities in hairs per mm² (the unit of the biology literature), angles in degrees.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Mapping

import numpy as np

from ..errors import InputError
from ..mesh.params import DEFAULT_PROXY_HAIRS
from ..schema import rules, tokens

if TYPE_CHECKING:  # the mesh stage's plain output; groom never loads pxr
    from ..mesh.read import MeshInput

log = logging.getLogger("usd_hairfield")

#: The density primvar's interpolations once read: the reader brings ``varying`` to ``vertex``.
INTERPOLATIONS = tuple(i for i in rules.PRIMVARS[tokens.DENSITY_PRIMVAR].interpolations if i != "varying")
METHODS = ("field", "wind")


@dataclass(frozen=True, eq=False)
class Region:
    """A ``HairFieldRegionAPI`` face subset.

    Attributes
    ----------
    name : the GeomSubset's name (also matched by region-restricted hair types, e.g. ``snout``).
    faces : (k,) int array of authored face indices.
    density : hairs/mm² on those faces.
    """

    name: str
    faces: np.ndarray
    density: float


@dataclass(frozen=True, eq=False)
class DensityPrimvar:
    """``primvars:hairfield:density`` flattened (indices already applied).

    Attributes
    ----------
    values : (k,) float array, hairs/mm²; k = 1, faces, points or face-vertices.
    interpolation : ``constant``, ``uniform``, ``vertex`` or ``faceVarying``.
    """

    values: np.ndarray
    interpolation: str


@dataclass(frozen=True)
class CoatRequest:
    """Everything the groom stage needs besides the mesh and the field.

    Attributes
    ----------
    preset : name of a built-in coat (``mouse``, ``grass``), see :mod:`.presets`.
    count : total number of hairs; 0 = density × area.
    seed : all randomness derives from it.
    lift_angle : degrees between the skin and the first segment of every hair.
    length_scale : factor on every hair length.
    region_blend : scene units over which region densities blend across a border (0 = hard).
    mm_per_unit : millimetres per scene unit (``metersPerUnit`` × 1000).
    regions : the mesh's region subsets; a later region wins where subsets overlap.
    density : the density primvar, or None for the preset's density.
    hair_types : ``HairTypeAPI`` instances, name → {field: value}; override or add preset types
        (fields as in :data:`.presets.TYPE_FIELDS`).
    method : ``field`` (the paper's method) or ``wind`` (its control experiment).
    wind_direction : mesh-local direction of the wind for ``method="wind"``.
    density_scale : (m, 3) factor on the density at every triangle corner (a painted density map
        sampled at the corners' UVs), None = 1 everywhere.
    root_pattern : ``blueNoise`` or ``follicles`` (reaction–diffusion spacing in developmental
        waves, :mod:`.follicles`); the wind control always has white-noise roots.
    gravity : 0…1, how far long hair is pulled towards ``down`` (SPEC §9).
    down : mesh-local unit direction of world −upAxis.
    proxy_hairs : hairs in the viewport proxy, at most (0 = no proxy; all of them for a smaller coat).
    max_hairs : cap coats at this many hairs (``--max-hairs``: the density scaled down), None = no cap.
    memory_budget : refuse coats whose estimated memory exceeds this many bytes.
    """

    preset: str = tokens.PRESET_MOUSE
    count: int = 0
    seed: int = 0
    lift_angle: float = 20.0
    length_scale: float = 1.0
    region_blend: float = 0.0
    mm_per_unit: float = 10.0
    regions: tuple[Region, ...] = ()
    density: DensityPrimvar | None = None
    hair_types: Mapping[str, Mapping[str, float]] = field(default_factory=lambda: MappingProxyType({}))
    method: str = "field"
    wind_direction: tuple = (0.0, 0.0, -1.0)
    density_scale: np.ndarray | None = None
    max_hairs: int | None = None
    root_pattern: str = tokens.ROOT_PATTERN_BLUE_NOISE
    gravity: float = 0.0
    down: tuple = (0.0, -1.0, 0.0)
    proxy_hairs: int = DEFAULT_PROXY_HAIRS
    memory_budget: int = 4 << 30


def check_request(request: CoatRequest) -> None:
    """Raise :class:`~usd_hairfield.errors.InputError` for values no coat can be grown from."""
    if request.method not in METHODS:
        raise InputError(f"unknown method {request.method!r} (expected one of {', '.join(METHODS)})")
    for key in ("preset", "count", "lift_angle", "length_scale", "region_blend", "root_pattern",
                "proxy_hairs", "gravity"):
        rules.FIELD_SETTINGS[key].check(getattr(request, key))
    if not (np.isfinite(request.mm_per_unit) and request.mm_per_unit > 0.0):
        raise InputError(f"metersPerUnit must be positive (got {request.mm_per_unit} mm per unit)")
    if request.density is not None and request.density.interpolation not in INTERPOLATIONS:
        raise InputError(f"{tokens.DENSITY_PRIMVAR} has unsupported interpolation "
                         f"{request.density.interpolation!r}")


def coat_request(source: "MeshInput", *, method: str, max_hairs: int | None,
                 wind_direction=(0.0, -1.0, 0.0), density_scale: np.ndarray | None = None,
                 down=(0.0, -1.0, 0.0)) -> CoatRequest:
    """The groom stage's request for one mesh read by the mesh stage.

    ``density_scale`` is the painted density map sampled at the triangle corners
    (:func:`usd_hairfield.io.density_map.painted_density_scale`), None where there is none;
    ``down`` is world −upAxis in the mesh's local space, where gravity pulls.
    """
    density = None
    if source.density_values is not None:
        density = DensityPrimvar(source.density_values, source.density_interpolation)
    return CoatRequest(
        preset=source.params.preset, count=source.params.count, seed=source.params.seed,
        lift_angle=source.params.lift_angle, length_scale=source.params.length_scale,
        region_blend=source.params.region_blend, mm_per_unit=source.meters_per_unit * 1000.0,
        regions=tuple(Region(r.name, r.faces, r.density) for r in source.regions),
        density=density, density_scale=density_scale, hair_types=source.hair_types, method=method,
        wind_direction=tuple(float(x) for x in wind_direction), max_hairs=max_hairs,
        root_pattern=source.params.root_pattern, proxy_hairs=source.params.proxy_hairs,
        gravity=source.params.gravity, down=tuple(float(x) for x in down))
