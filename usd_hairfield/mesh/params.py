"""The uniform settings of a groomed mesh (HairFieldAPI attributes), as a plain dataclass."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import tokens

#: Defaults equal the fallbacks of ``schemas/schema.usda`` (a test keeps the two in step).
DEFAULT_EDGE_WEIGHT = 10.0
#: Per unit length of stroke, like W of an edge line, but ten times the edge default: a stroke is
#: there to win near it. On a unit sphere with a unit source and sink at the poles, a stroke along a
#: quarter of the equator (across the flow) is followed within 6° (median; 11° at the 95th
#: percentile) over a band of 5 % of the sphere's size about it; with 10 the field there stays 34°
#: off the stroke. The caps keep to their meridians (median 7°).
DEFAULT_COMB_WEIGHT = 100.0
DEFAULT_LIFT_ANGLE = 20.0
DEFAULT_MAP_RESOLUTION = 1024
#: Hairs in a mesh's viewport proxy: a few points each, light in any viewport (SPEC §13).
DEFAULT_PROXY_HAIRS = 50_000


@dataclass(frozen=True)
class HairFieldParams:
    """The HairFieldAPI uniforms of one mesh (SPEC §2.1); their rules are ``schema.rules.FIELD_SETTINGS``.

    Attributes
    ----------
    preset : built-in coat name (``mouse``, ``grass``).
    count : total number of hairs, 0 = from density × area.
    seed : seed of all randomness.
    edge_weight : default weight W of edge constraints (dimensionless).
    comb_weight : weight of comb strokes per unit length (dimensionless, as ``edge_weight``).
    lift_angle : degrees between the skin and the first segment of a hair.
    length_scale : factor on every hair length.
    region_blend : scene units over which region densities blend.
    gravity : 0…1, how far long hair hangs towards −upAxis (SPEC §9).
    root_pattern : how roots are placed, ``blueNoise`` or ``follicles`` (SPEC §14).
    proxy_hairs : hairs in the viewport proxy (at most; 0 = no proxy).
    bake_direction_map : bake the direction map for this mesh.
    direction_map_resolution : texels along each side of the map.
    """

    preset: str = tokens.PRESET_MOUSE
    count: int = 0
    seed: int = 0
    edge_weight: float = DEFAULT_EDGE_WEIGHT
    comb_weight: float = DEFAULT_COMB_WEIGHT
    lift_angle: float = DEFAULT_LIFT_ANGLE
    length_scale: float = 1.0
    region_blend: float = 0.0
    gravity: float = 0.0
    root_pattern: str = tokens.ROOT_PATTERN_BLUE_NOISE
    proxy_hairs: int = DEFAULT_PROXY_HAIRS
    bake_direction_map: bool = False
    direction_map_resolution: int = DEFAULT_MAP_RESOLUTION
