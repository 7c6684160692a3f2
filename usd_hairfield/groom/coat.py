"""The groom stage: roots, hair types and hair curves on a triangle mesh (plain numpy, no ``pxr``).

``plan_coat`` decides everything that is cheap per hair (where each root is, its type and region);
``grow_chunk`` turns any range of the plan into curves; the viewport proxy takes its hairs from them
(:mod:`.proxy`). A hair's curve depends only on the plan and its index, so growing ``[0, h)`` at once
or in pieces gives the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..errors import InputError
from ..memo import PerObject
from ..mesh.geometry import corner_blend, normalize_rows, project_to_tangent, row_norms, triangle_areas, vertex_normals
from ..mesh.topology import TriMesh
from ..schema import tokens
from .budget import capped_hairs, check_budget, estimate_hairs
from .grown import Coat
from .density import density_field
from .follicles import follicle_roots
from .presets import HairType, resolve_types, straight_type
from .proxy import proxy_subset
from .request import CoatRequest, check_request
from .roots import blue_noise_roots, white_noise_roots
from .sampling import allocate
from .reach import face_lean, reach_table
from .convex import convex_triangles
from .shapes import (GROW_BLOCK, LAID_SEGMENTS, PIECE_JITTER, SIZE_CUT, TypeTable, grow_shapes,
                     hair_point_counts)
from .skin import skin_walk
from .streamlines import CoatSkin, Skin, checked_length, walk_moves


class FieldSampler(Protocol):
    """What the groom stage needs of a field: directions and normals at points of the mesh
    (:class:`usd_hairfield.field.TangentField` is one)."""

    def directions(self, mesh: TriMesh, triangle: np.ndarray, barycentric: np.ndarray,
                   normals: np.ndarray | None = None) -> np.ndarray:
        """(h, 3) unit directions tangent to ``normals`` (this field's own, computed if ``None``)."""

    def normals(self, mesh: TriMesh, triangle: np.ndarray, barycentric: np.ndarray) -> np.ndarray:
        """(h, 3) unit smooth normals."""


@dataclass(frozen=True, eq=False)
class CoatPlan:
    """Every hair's root, type and region, and what growing needs besides the mesh and field.

    Attributes
    ----------
    request : the request planned.
    types : the hair types (preset with overrides, or the control's single straight type).
    root_triangle : (h,) index into ``mesh.triangles``, int32 (int16 on a mesh that small).
    root_barycentric : (h, 3) float64 weights of that triangle's corners.
    type_id : (h,) int16 index into ``types``.
    region_id : (h,) int16 index into ``request.regions``, -1 for none.
    (The plan lives through the whole growth, so its indices are held narrow (:func:`narrow_index`),
    at most 36 bytes a hair; each block widens its own rows to the :class:`Coat`'s types.)
    region_area_mm2 : (R + 1,) skin area of every region in mm², the last entry outside any region.
    salt : seeds the per-hair random numbers of the shapes.
    smooth_normals : (n, 3) vertex normals, for ``method="wind"`` (no field there).
    proxy_index : (k,) sorted int64 indices of the viewport proxy's hairs, None for no proxy.
    asked_hairs : the hairs the request asked for before ``max_hairs`` capped them.
    """

    request: CoatRequest
    types: tuple[HairType, ...]
    root_triangle: np.ndarray
    root_barycentric: np.ndarray
    type_id: np.ndarray
    region_id: np.ndarray
    region_area_mm2: np.ndarray
    salt: int
    smooth_normals: np.ndarray | None = None
    proxy_index: np.ndarray | None = None
    asked_hairs: int = 0

    @property
    def n_hairs(self) -> int:
        return len(self.root_triangle)

    @property
    def type_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.types)

    @property
    def region_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.request.regions)


def plan_coat(mesh: TriMesh, field: FieldSampler | None, request: CoatRequest) -> CoatPlan:
    """Place every root and choose every hair's type (the budget is checked before any sampling).

    Raises
    ------
    InputError
        Invalid request values, or no field for ``method="field"``.
    ConstraintError
        Bad density primvar, region or hair type values.
    BudgetError
        The coat (after the ``request.max_hairs`` cap) would exceed ``request.memory_budget``.
    """
    check_request(request)
    if request.method == "field" and field is None:
        raise InputError("method 'field' needs a solved tangent field")
    types = resolve_types(request.preset, request.hair_types)
    if request.method == "wind":
        types = (straight_type(types),)
    asked = estimate_hairs(mesh, request)
    n = capped_hairs(asked, request)
    check_budget(n, request, types, lambda: streamline_shares(mesh, request, types))

    # spawn(5)'s first four children are spawn(4)'s: the proxy's seed leaves the coat as it was.
    roots_seed, probe_seed, type_seed, salt_seed, proxy_seed = np.random.SeedSequence(
        int(request.seed)).spawn(5)
    density = density_field(mesh, request, np.random.default_rng(probe_seed))
    region_names = tuple(r.name for r in request.regions)
    if request.method == "field" and request.root_pattern == tokens.ROOT_PATTERN_FOLLICLES:
        # Follicles come in waves, one type per wave: placement assigns the types.
        tri, bary, type_id = follicle_roots(density, types, n, region_names,
                                            np.random.default_rng(roots_seed))
        region_id = density.tri_region[tri]
    else:
        sample = white_noise_roots if request.method == "wind" else blue_noise_roots
        tri, bary = sample(density, n, np.random.default_rng(roots_seed))
        region_id = density.tri_region[tri]
        type_id = allocate_types(types, region_id, region_names, np.random.default_rng(type_seed))
    n_regions = len(request.regions)
    region_area = np.bincount(np.where(density.tri_region >= 0, density.tri_region, n_regions),
                              weights=density.area_mm2, minlength=n_regions + 1)
    salt = int(salt_seed.generate_state(1, dtype=np.uint64)[0])
    normals = vertex_normals(mesh) if request.method == "wind" else None
    proxy = (proxy_subset(density, tri, bary, request.proxy_hairs, np.random.default_rng(proxy_seed))
             if request.proxy_hairs > 0 else None)
    return CoatPlan(request, types, narrow_index(tri, len(mesh.triangles)), bary,
                    narrow_index(type_id, len(types)), narrow_index(region_id, n_regions), region_area,
                    salt, normals, proxy, asked)


def narrow_index(index: np.ndarray, count: int) -> np.ndarray:
    """``index`` (indices below ``count``, or -1) as int16 where ``count`` allows, else int32."""
    return index.astype(np.int16 if count < np.iinfo(np.int16).max else np.int32)


def streamline_shares(mesh: TriMesh, request: CoatRequest, types: tuple[HairType, ...]) -> np.ndarray:
    """(T,) an upper bound of the share of each type's hairs grown as streamlines: all under
    gravity; otherwise the area share of the triangles where its longest hair is longer than a
    straight one may be somewhere (the coat's reach table, which growing reuses). 0 for the wind."""
    if request.method == "wind":
        return np.zeros(len(types))
    if request.gravity > 0.0:
        return np.ones(len(types))
    table = TypeTable.of(types, request.mm_per_unit, request.length_scale)
    longest = table.length_mean + SIZE_CUT * table.length_std_dev
    present = np.array([t.fraction > 0.0 for t in types])
    reach, rise = coat_reach(table, present, np.radians(request.lift_angle))
    least = reach_table(mesh, reach, rise).least
    area = triangle_areas(mesh)
    return np.array([area[least < length].sum() for length in longest]) / max(area.sum(), 1e-300)


def coat_reach(table: TypeTable, present: np.ndarray, lift: float) -> tuple[float, float]:
    """The reach table's key of a coat: the longest hair its types ``present`` can draw (scene
    units) and their lowest line (radians)."""
    reach = float(np.max((table.length_mean + SIZE_CUT * table.length_std_dev)[present], initial=0.0))
    rise = lift - 0.5 * float(np.max(np.minimum(table.droop, lift)[present], initial=0.0))
    return reach, rise


def allocate_types(types: tuple[HairType, ...], region_id: np.ndarray, region_names: tuple[str, ...],
                   rng: np.random.Generator) -> np.ndarray:
    """(h,) int32 type of every hair: exact shares (largest remainder), placed by a seeded permutation.

    A type restricted to regions takes its fraction of the hairs in the regions whose names contain
    one of its ``regions`` substrings; the other types share the rest by their fractions.
    """
    type_id = np.full(len(region_id), -1, dtype=np.int32)
    lowered = [name.lower() for name in region_names]
    for t_index, t in enumerate(types):
        allowed = [r for r, name in enumerate(lowered) if any(part in name for part in t.regions)]
        if not allowed:
            continue            # no hair is eligible: the permutation of none would draw nothing
        eligible = np.flatnonzero(np.isin(region_id, allowed) & (type_id < 0))
        take = int(round(t.fraction * len(eligible)))
        type_id[permuted(rng, eligible)[:take]] = t_index
    share = np.array([0.0 if t.regions else t.fraction for t in types])
    # The labels narrow from the start: their repeat is as many bytes as the hairs, not eight times.
    label = np.arange(len(types), dtype=np.min_scalar_type(len(types)))
    free = np.flatnonzero(type_id < 0)
    type_id[free] = permuted(rng, np.repeat(label, allocate(len(free), share)))
    return type_id


def permuted(rng: np.random.Generator, values: np.ndarray) -> np.ndarray:
    """``rng.permutation(values)`` of non-negative integers, in the narrowest unsigned type that holds
    them. A generator's shuffle draws the same numbers for every array of one length, whatever its
    type, so the order is the same; its random swaps move fewer bytes (ten million type labels as
    bytes take about half the time of int32 ones)."""
    if not len(values):
        return values
    return rng.permutation(values.astype(np.min_scalar_type(int(values.max())), copy=False))


def grow_chunk(mesh: TriMesh, field: FieldSampler | None, plan: CoatPlan, start: int, stop: int,
               block: int = GROW_BLOCK, mapper=map) -> Coat:
    """The curves of hairs ``[start, stop)`` of the plan, grown ``block`` hairs at a time.

    ``mapper`` grows the blocks: ``map``, or a thread pool's ``map`` (numpy releases the GIL on the
    shapes' large array operations); either gives them back in order, and each is copied into the
    chunk's arrays as it comes (:meth:`Coat.filled`).
    """
    start = max(0, int(start))
    stop = max(start, min(plan.n_hairs, int(stop)))
    blocks = [np.arange(a, min(a + block, stop), dtype=np.int64)
              for a in range(start, max(stop, start + 1), block)]
    most = np.array([most_points(t) for t in plan.types], dtype=np.int64)
    return Coat.filled(mapper(lambda index: grow_hairs(mesh, field, plan, index), blocks), stop - start,
                       int(most[plan.type_id[start:stop]].sum()))


def most_points(hair_type: HairType) -> int:
    """The most curve points a hair of this type can have: a streamline's, of the number of pieces
    (bends + 1, the bends drawn between ``bends`` and ``bends_max``) that needs the most."""
    fewest, most = sorted((int(hair_type.bends), int(hair_type.bends_max)))
    pieces = np.arange(fewest, most + 1) + 1
    return int(hair_point_counts(pieces, np.ones(len(pieces), dtype=bool)).max())


def grow_hairs(mesh: TriMesh, field: FieldSampler | None, plan: CoatPlan, index: np.ndarray) -> Coat:
    """The curves of the plan's hairs ``index`` ((h,) int64, ascending), each as in any chunk."""
    request = plan.request
    # Rows are gathered by np.take: several times faster than fancy indexing, the same values.
    tri = np.take(plan.root_triangle, index).astype(np.int64)
    bary = np.take(plan.root_barycentric, index, axis=0)
    corners = np.take(mesh.triangles, tri, axis=0)
    root = corner_blend(mesh, "points", corners, bary)
    if request.method == "wind":
        normal = normalize_rows(corner_blend(plan, "smooth_normals", corners, bary))
        wanted = np.broadcast_to(np.asarray(request.wind_direction, dtype=np.float64), normal.shape)
        direction = tangent_directions(wanted, normal)
    else:
        # The field's directions are unit and tangent already: no second projection.
        normal = np.asarray(field.normals(mesh, tri, bary), dtype=np.float64)
        direction = np.asarray(field.directions(mesh, tri, bary, normals=normal), dtype=np.float64)
    type_id = np.take(plan.type_id, index).astype(np.int32)
    table = TypeTable.of(plan.types, request.mm_per_unit, request.length_scale,
                         one_size=request.method == "field" and request.root_pattern == tokens.ROOT_PATTERN_FOLLICLES)
    lift = np.radians(request.lift_angle)
    # The control experiment keeps its straight hairs: the wind does not follow the skin.
    skin = (skin_of(mesh, field, plan, tri, bary, root, direction, normal, table, lift)
            if request.method != "wind" else None)
    points, counts, widths = grow_shapes(root, direction, normal, type_id, index, plan.salt, table,
                                         lift, skin)
    return Coat(points=points, curve_vertex_counts=counts, widths=widths, type_id=type_id,
                type_names=plan.type_names,
                type_colors=np.array([t.color for t in plan.types], dtype=np.float32),
                root_triangle=tri, root_barycentric=bary,
                root_direction=direction.astype(np.float32), region_id=np.take(plan.region_id, index).astype(np.int32),
                region_names=plan.region_names)


def grows_over_skin(plan: CoatPlan, reach: float, checked: float) -> bool:
    """Whether the coat is grown against the skin (streamlines where needed, the clearance pass).

    A coat under gravity is, and so is one whose longest hair (``reach``, :func:`coat_reach`) reaches
    farther than the clearance pass checks (``checked``: five typical edges of the mesh,
    :func:`.streamlines.checked_length`). Shorter coats
    keep the straight shapes drawn in their root's frame, only turned up where the root's face, or
    the face across a valley edge ahead, rises across them (:meth:`.streamlines.Skin.tilt`), and
    where they would still cross a face (:mod:`.crossing`): on the mouse at ``lengthScale`` 1 the
    walk moved 8 % of the hairs (median displacement 0) for a fifth more of the whole process's
    time, and the clearance pass on every hair makes the process 7× as long
    (``benchmarks/RESULTS.md``).
    """
    return plan.request.gravity > 0 or reach > checked


def skin_of(mesh: TriMesh, field: FieldSampler, plan: CoatPlan, tri: np.ndarray, bary: np.ndarray,
            root: np.ndarray, direction: np.ndarray, normal: np.ndarray, table: TypeTable,
            lift: float) -> Skin:
    """The :class:`Skin` a chunk's hairs are drawn against: its roots, and the coat's tables
    (:func:`coat_skin`, built once per plan whatever the chunk); a short coat's has no reach table
    (:func:`grows_over_skin`): its hairs are drawn straight, turned up to clear the faces ahead."""
    return Skin(mesh, field, tri, bary, root, direction, normal, coat_skin(mesh, field, plan, table, lift))


_COAT_SKINS = PerObject()


def coat_skin(mesh: TriMesh, field: FieldSampler, plan: CoatPlan, table: TypeTable, lift: float) -> CoatSkin:
    """The plan's :class:`CoatSkin`, built once per plan: chunks growing in threads wait for the
    first one's build instead of each making its own. Its reach table is the coat's (the longest
    hair its types can draw, their lowest line: of the types it has)."""
    return _COAT_SKINS.get(plan, lambda: _build_coat_skin(mesh, field, plan, table, lift))


def _build_coat_skin(mesh: TriMesh, field: FieldSampler, plan: CoatPlan, table: TypeTable,
                     lift: float) -> CoatSkin:
    down = normalize_rows(np.asarray(plan.request.down, dtype=np.float64)[None])[0]
    walk = skin_walk(mesh)
    lean = face_lean(mesh, field, walk.face_normal, walk.neighbour, walk.concave)
    present = np.bincount(plan.type_id, minlength=len(plan.types)) > 0
    reach, rise = coat_reach(table, present, lift)
    checked = checked_length(mesh)
    # The last pass's cells hold a streamline's longest segment (its pieces' jitter at the extremes)
    # and the thickest hair's radius; a long straight hair's longer segments are judged by the
    # nearest face its cells list (clearance._low). The straight hairs it does not take are decided
    # on their points against the faces that rise in their way (:mod:`.crossing`), of a short coat
    # every hair.
    radius = 0.5 * float(np.max((table.diameter_mean + SIZE_CUT * table.diameter_std_dev)[present], initial=0.0))
    longest = reach * (1.0 + PIECE_JITTER) / (1.0 - PIECE_JITTER) / LAID_SEGMENTS
    if not grows_over_skin(plan, reach, checked):
        return CoatSkin(None, down, float(plan.request.gravity), 0, lean, None, np.inf, reach, reach + radius)
    # Every streamline goes through the last pass; its grid is built only when a hair needs it
    # (streamlines.Skin.faces). Under gravity every hair is a streamline settled all the way: no
    # table asked (Skin.too_long).
    table = reach_table(mesh, reach, rise) if plan.request.gravity <= 0 else None
    return CoatSkin(table, down, float(plan.request.gravity), walk_moves(mesh, reach / LAID_SEGMENTS), lean,
                    longest + radius, checked,
                    min(reach, checked), checked + radius, convex_triangles(mesh, reach + radius))


def grow_coat(mesh: TriMesh, field: FieldSampler | None, request: CoatRequest) -> Coat:
    """Plan and grow a whole coat in one chunk."""
    plan = plan_coat(mesh, field, request)
    return grow_chunk(mesh, field, plan, 0, plan.n_hairs)


def tangent_directions(wanted: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(h, 3) unit vectors: ``wanted`` projected onto the tangent planes of ``normal``.

    Where ``wanted`` is (nearly) along the normal — the wind straight into the skin, a field at a
    source — any tangent direction is as good: the one towards the axis least along the normal.
    """
    tangent = project_to_tangent(wanted, normal)
    weak = ~(row_norms(tangent) > 1e-6 * np.maximum(row_norms(wanted), 1e-300))
    if weak.any():
        axis = np.eye(3)[np.argmin(np.abs(normal[weak]), axis=1)]
        tangent[weak] = np.cross(normal[weak], np.cross(axis, normal[weak]))
    return normalize_rows(tangent)
