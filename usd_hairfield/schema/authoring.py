"""Authoring the hair field schemas from Python, so nobody computes face-corner indices by hand.

Every ``set_*`` function replaces what was there (the constraints of one kind are set as a whole) and
applies ``HairFieldAPI`` to the mesh if it is not applied yet. Every ``get_*`` function reads through
the pipeline's own reader (``mesh.read``), so it returns what the pipeline will see: indexed primvars
flattened, zeros where nothing is authored.

Edge encoding (SPEC §2.1): an edge is given as a vertex pair ``(a, b)`` with a value ``v``, > 0 meaning
the field follows a → b. The value is written on **one** half-edge, the faceVarying element of the
face corner where the half-edge starts: on a half-edge running a → b as ``+v`` if the mesh has one
(always, for an interior edge of a consistently wound mesh), else on the one running b → a as ``−v``
(a boundary edge wound the other way). The twin half-edge gets 0. Reading combines the half-edges of
an edge that carry a value by averaging their contributions along the edge's ``low → high``
direction (``mesh.constraints.edge_constraints``), so a value written on either half-edge, or
consistently on both, reads back the same.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable, Mapping

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt

from ..errors import ConstraintError, InputError
from ..field.constraints import edge_constraints
from ..mesh.read import read_mesh_input, read_points
from ..mesh.topology import TriMesh, build_trimesh, half_edges, lookup_keys
from . import tokens

_INT32 = (-2**31, 2**31 - 1)


# Checked conversions of user values ------------------------------------------------------------------

def _integer(value) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(value)
    return operator.index(value)


def _boolean(value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(value)
    return bool(value)


def _finite(value) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(value)
    return value


def _checked(prim: Usd.Prim, what: str, value, convert, valid, rule: str):
    """``convert(value)`` if that works and passes ``valid``, else an InputError naming the prim."""
    try:
        converted = convert(value)
    except (TypeError, ValueError):
        converted = None
    if converted is None or not valid(converted):
        raise InputError(f"{what} must be {rule}, not {value!r}", prim=str(prim.GetPath()))
    return converted


_ANY = (lambda v: True, "")
_NON_NEGATIVE = (lambda v: v >= 0, "a finite number >= 0")
_POSITIVE = (lambda v: v > 0, "a finite number > 0")

# keyword of apply_hair_field → (attribute, conversion, validity, rule as the error states it)
_FIELD_SETTINGS = {
    "count": (tokens.COUNT, _integer, lambda v: 0 <= v <= _INT32[1], "an integer in 0..2147483647"),
    "seed": (tokens.SEED, _integer, lambda v: _INT32[0] <= v <= _INT32[1], "a 32-bit integer"),
    "edge_weight": (tokens.EDGE_WEIGHT, _finite, *_NON_NEGATIVE),
    "lift_angle": (tokens.LIFT_ANGLE, _finite, lambda v: 0 < v <= 90, "an angle in (0, 90] degrees"),
    "length_scale": (tokens.LENGTH_SCALE, _finite, *_POSITIVE),
    "region_blend": (tokens.REGION_BLEND, _finite, *_NON_NEGATIVE),
    "bake_direction_map": (tokens.BAKE_DIRECTION_MAP, _boolean, _ANY[0], "True or False"),
    "direction_map_resolution": (tokens.DIRECTION_MAP_RESOLUTION, _integer, lambda v: 1 <= v <= 32768,
                                 "an integer in 1..32768"),
}

# keyword of set_hair_type → (field of hairtype:<name>:<field>, conversion, validity, rule)
_HAIR_TYPE_SETTINGS = {
    "fraction": ("fraction", _finite, *_NON_NEGATIVE),
    "length_mean": ("lengthMean", _finite, *_POSITIVE),
    "length_std_dev": ("lengthStdDev", _finite, *_NON_NEGATIVE),
    "diameter_mean": ("diameterMean", _finite, *_POSITIVE),
    "diameter_std_dev": ("diameterStdDev", _finite, *_NON_NEGATIVE),
    "bends": ("bends", _integer, lambda v: 0 <= v <= 64, "an integer in 0..64"),
    "bend_angle": ("bendAngle", _finite, lambda v: 0 <= v <= 180, "an angle in 0..180 degrees"),
    "tip_taper": ("tipTaper", _finite, lambda v: 0 <= v <= 1, "a number in 0..1"),
}


# The mesh -------------------------------------------------------------------------------------------

def _mesh(prim: Usd.Prim) -> UsdGeom.Mesh:
    if not prim or not prim.IsA(UsdGeom.Mesh):
        what = f"a {prim.GetTypeName() or 'typeless'} prim" if prim else "an invalid prim"
        raise InputError(f"{tokens.HAIR_FIELD_API} and {tokens.HAIR_TYPE_API} apply to Mesh prims only; "
                         f"this is {what}",
                         prim=str(prim.GetPath()) if prim else None)
    return UsdGeom.Mesh(prim)


def _topology(prim: Usd.Prim) -> TriMesh:
    """The mesh's topology, checked the way the pipeline checks it."""
    mesh = _mesh(prim)
    time = Usd.TimeCode.EarliestTime()   # an animated mesh may have no default-time points
    try:
        return build_trimesh(read_points(prim, time), mesh.GetFaceVertexCountsAttr().Get(time) or [],
                             mesh.GetFaceVertexIndicesAttr().Get(time) or [])
    except InputError as exc:
        raise exc.located(prim=str(prim.GetPath()))


def _hair_field(prim: Usd.Prim) -> Usd.Prim:
    """The mesh prim with HairFieldAPI applied (applying it if needed)."""
    _mesh(prim)
    if not prim.HasAPI(tokens.HAIR_FIELD_API) and not prim.ApplyAPI(tokens.HAIR_FIELD_API):
        raise InputError(f"cannot apply {tokens.HAIR_FIELD_API} in the current edit target",
                         prim=str(prim.GetPath()))
    return prim


# Primvars ---------------------------------------------------------------------------------------

def _write_primvar(prim: Usd.Prim, name: str, values: np.ndarray, interpolation: str) -> None:
    primvar = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(name, Sdf.ValueTypeNames.FloatArray, interpolation)
    primvar.SetInterpolation(interpolation)
    primvar.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(values, dtype=np.float32)))
    if primvar.IsIndexed():
        primvar.BlockIndices()


def _dense(prim: Usd.Prim, values, size: int, what: str) -> np.ndarray:
    """A ``{index: value}`` mapping or a full array as a checked (size,) float64 array."""
    where = str(prim.GetPath())
    if isinstance(values, Mapping):
        try:
            index = np.fromiter((_integer(k) for k in values), dtype=np.int64, count=len(values))
            given = np.fromiter((float(v) for v in values.values()), dtype=np.float64, count=len(values))
        except (TypeError, ValueError):
            raise ConstraintError(f"{what} constraints must map {what} indices to numbers",
                                  prim=where) from None
        if index.size and (index.min() < 0 or index.max() >= size):
            raise ConstraintError(f"{what} index out of range 0..{size - 1}", prim=where)
        dense = np.zeros(size)
        dense[index] = given
    else:
        dense = np.asarray(values, dtype=np.float64).ravel()
        if len(dense) != size:
            raise ConstraintError(f"{len(dense)} {what} values given, the mesh has {size} {what}s",
                                  prim=where)
    if not np.all(np.isfinite(dense)):
        raise ConstraintError(f"{what} constraints must be finite", prim=where)
    return dense


# Public API -------------------------------------------------------------------------------------

def apply_hair_field(mesh_prim: Usd.Prim, *, preset: str | None = None, count: int | None = None,
                     seed: int | None = None, edge_weight: float | None = None,
                     lift_angle: float | None = None, length_scale: float | None = None,
                     region_blend: float | None = None, bake_direction_map: bool | None = None,
                     direction_map_resolution: int | None = None, density: float | None = None,
                     density_map: str | None = None) -> Usd.Prim:
    """Apply ``HairFieldAPI`` to a mesh and author the settings that are given (None = leave as is).

    Parameters
    ----------
    mesh_prim : a ``Mesh`` prim.
    preset : one of the schema's ``hairfield:preset`` tokens (``mouse``, ``grass``).
    count : total number of hairs, 0 = density × area.
    seed : 32-bit seed of all randomness.
    edge_weight : default weight W of edge constraints (dimensionless, >= 0).
    lift_angle : angle between skin and the first segment of a hair, degrees in (0, 90].
    length_scale : factor on every hair length (> 0).
    region_blend : width of density blending across region borders, scene units (>= 0).
    bake_direction_map, direction_map_resolution : bake the direction map, its size in texels.
    density : hairs/mm², authored as a constant ``primvars:hairfield:density``.
    density_map : asset path of a painted density map.

    Returns
    -------
    The prim.

    Raises
    ------
    InputError
        The prim is not a Mesh, or a value is out of range (nothing is authored then).
    """
    prim = mesh_prim
    _mesh(prim)
    given = dict(count=count, seed=seed, edge_weight=edge_weight, lift_angle=lift_angle,
                 length_scale=length_scale, region_blend=region_blend,
                 bake_direction_map=bake_direction_map, direction_map_resolution=direction_map_resolution)
    values = {_FIELD_SETTINGS[key][0]: _checked(prim, key, value, *_FIELD_SETTINGS[key][1:])
              for key, value in given.items() if value is not None}
    if preset is not None:
        allowed = list(Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(tokens.HAIR_FIELD_API)
                       .GetPropertyDefinition(tokens.PRESET).GetMetadata("allowedTokens"))
        values[tokens.PRESET] = _checked(prim, "preset", preset, str, lambda v: v in allowed,
                                         "one of " + ", ".join(allowed))
    if density is not None:
        density = _checked(prim, "density", density, _finite, *_NON_NEGATIVE)
    if density_map is not None:
        values[tokens.DENSITY_MAP] = Sdf.AssetPath(_checked(prim, "density_map", density_map, str,
                                                            bool, "a non-empty asset path"))
    _hair_field(prim)
    for name, value in values.items():
        prim.GetAttribute(name).Set(value)
    if density is not None:
        _write_primvar(prim, tokens.DENSITY_PRIMVAR, np.array([density]), UsdGeom.Tokens.constant)
    return prim


def set_vertex_constraints(mesh_prim: Usd.Prim, strengths) -> None:
    """Author ``primvars:hairfield:vertexConstraint``: > 0 a sink, < 0 a source, 0 none.

    Parameters
    ----------
    strengths : ``{point_index: strength}`` (other points 0) or an (n,) array, n = number of points.
    """
    values = _dense(mesh_prim, strengths, _topology(mesh_prim).n_points, "point")
    _write_primvar(_hair_field(mesh_prim), tokens.VERTEX_CONSTRAINT, values, UsdGeom.Tokens.vertex)


def get_vertex_constraints(mesh_prim: Usd.Prim) -> np.ndarray:
    """(n,) float64 vertex constraint of every point as the pipeline reads it, 0 where none."""
    return read_mesh_input(mesh_prim).vertex_constraint


def set_face_constraints(mesh_prim: Usd.Prim, strengths) -> None:
    """Author ``primvars:hairfield:faceConstraint``: > 0 a vortex following the face's orientation.

    Parameters
    ----------
    strengths : ``{face_index: strength}`` (other faces 0) or an (F,) array, F = number of faces.
    """
    values = _dense(mesh_prim, strengths, _topology(mesh_prim).n_faces, "face")
    _write_primvar(_hair_field(mesh_prim), tokens.FACE_CONSTRAINT, values, UsdGeom.Tokens.uniform)


def get_face_constraints(mesh_prim: Usd.Prim) -> np.ndarray:
    """(F,) float64 face constraint of every authored face as the pipeline reads it, 0 where none."""
    return read_mesh_input(mesh_prim).face_constraint


def set_edge_constraints(mesh_prim: Usd.Prim, edges, weights=None) -> None:
    """Author edge constraints given as vertex pairs (see the module docstring for the encoding).

    Parameters
    ----------
    edges : ``[((a, b), value), ...]`` or ``{(a, b): value}``; value > 0: the field follows a → b,
        < 0: it runs b → a. Each edge at most once.
    weights : None (``hairfield:edgeWeight`` applies; an authored ``primvars:hairfield:edgeWeight``
        is blocked), one weight for all, or one per edge (dimensionless, >= 0).

    Raises
    ------
    ConstraintError
        A pair is not an edge of the mesh, an edge is given twice, or a value is not finite.
    """
    mesh = _topology(mesh_prim)
    n_points, indices = mesh.n_points, mesh.face_vertex_indices
    where = str(mesh_prim.GetPath())
    items = list(edges.items() if isinstance(edges, Mapping) else edges)
    try:
        pairs = np.array([pair for pair, _ in items], dtype=np.int64).reshape(len(items), 2)
        values = np.array([value for _, value in items], dtype=np.float64).reshape(len(items))
    except (TypeError, ValueError) as exc:
        raise ConstraintError(f"edge constraints must be ((a, b), value) items: {exc}", prim=where) from None
    if not np.all(np.isfinite(values)):
        raise ConstraintError("edge constraints must be finite", prim=where)
    if weights is not None:
        weights = np.broadcast_to(np.asarray(weights, dtype=np.float64), values.shape) \
            if np.ndim(weights) == 0 else np.asarray(weights, dtype=np.float64).ravel()
        if len(weights) != len(values) or not np.all(np.isfinite(weights) & (weights >= 0)):
            raise ConstraintError(f"edge weights must be {len(values)} finite numbers >= 0", prim=where)

    tail, head = half_edges(mesh.face_vertex_counts, indices)
    n = max(n_points, int(pairs.max(initial=0)) + 1)
    undirected = np.sort(pairs, axis=1) @ np.array([n, 1])
    unique, seen = np.unique(undirected, return_counts=True)
    if np.any(seen > 1):
        a, b = divmod(int(unique[np.argmax(seen)]), n)
        raise ConstraintError(f"edge ({a}, {b}) is given more than once", prim=where)
    # First half-edge running each way; a→b preferred so interior edges keep the user's direction.
    directed, first = np.unique(tail * n + head, return_index=True)
    along = lookup_keys(directed, first, pairs[:, 0] * n + pairs[:, 1])
    against = lookup_keys(directed, first, pairs[:, 1] * n + pairs[:, 0])
    missing = (along < 0) & (against < 0) | (pairs[:, 0] == pairs[:, 1])
    if missing.any():
        listed = ", ".join(f"({a}, {b})" for a, b in pairs[missing][:5])
        raise ConstraintError(f"{int(missing.sum())} vertex pair(s) are not edges of the mesh: {listed}",
                              prim=where)
    use_along = along >= 0
    slot = np.where(use_along, along, against)
    encoded = np.zeros(len(indices))
    encoded[slot] = np.where(use_along, values, -values)

    prim = _hair_field(mesh_prim)
    _write_primvar(prim, tokens.EDGE_CONSTRAINT, encoded, UsdGeom.Tokens.faceVarying)
    if weights is None:
        weight_attr = prim.GetAttribute(tokens.EDGE_WEIGHT_PRIMVAR)
        if weight_attr.HasAuthoredValue():
            weight_attr.Block()
    else:
        encoded_weights = np.zeros(len(indices))
        encoded_weights[slot] = weights
        _write_primvar(prim, tokens.EDGE_WEIGHT_PRIMVAR, encoded_weights, UsdGeom.Tokens.faceVarying)


def get_edge_constraints(mesh_prim: Usd.Prim, *, with_weights: bool = False) -> list:
    """The edge constraints as the pipeline reads them, as vertex pairs: the inverse of
    :func:`set_edge_constraints`.

    Returns
    -------
    ``[((a, b), value), ...]`` sorted by ``(a, b)``, with ``a < b`` and the value along a → b (> 0:
    the field follows a → b); only edges with a non-zero value. With ``with_weights``, items are
    ``((a, b), value, weight)``, the weight being ``hairfield:edgeWeight`` where no
    ``primvars:hairfield:edgeWeight`` is authored.
    """
    read = read_mesh_input(mesh_prim)
    values, weights = edge_constraints(read.mesh, read.edge_constraint, read.edge_weight)
    used = np.flatnonzero(values)
    pairs = [(int(a), int(b)) for a, b in read.mesh.edges[used]]
    if with_weights:
        return [(pair, float(v), float(w)) for pair, v, w in zip(pairs, values[used], weights[used])]
    return [(pair, float(v)) for pair, v in zip(pairs, values[used])]


def add_region(mesh_prim: Usd.Prim, name: str, face_indices: Iterable[int],
               density_per_mm2: float) -> UsdGeom.Subset:
    """Define a region of the coat: a face GeomSubset with ``HairFieldRegionAPI`` and its density.

    The subset is the mesh's child ``name`` in family ``hairfield:regions``; the family is made
    ``nonOverlapping`` unless it already is a ``partition``. Defining a region again replaces it.

    Parameters
    ----------
    name : a valid prim name.
    face_indices : indices of the mesh's faces in the region (at least one).
    density_per_mm2 : hairs per mm² of skin (>= 0).

    Raises
    ------
    InputError
        A bad name, a child of that name that is not a GeomSubset, or a bad density.
    ConstraintError
        Face indices out of range, or faces already in another region.
    """
    n_faces = _topology(mesh_prim).n_faces
    where = str(mesh_prim.GetPath())
    if not Tf.IsValidIdentifier(name):
        raise InputError(f"region name {name!r} is not a valid prim name", prim=where)
    density = _checked(mesh_prim, "density_per_mm2", density_per_mm2, _finite, *_NON_NEGATIVE)
    faces = np.unique(np.asarray(list(face_indices), dtype=np.int64))
    if faces.size == 0 or faces[0] < 0 or faces[-1] >= n_faces:
        raise ConstraintError(f"region {name!r} needs face indices in 0..{n_faces - 1}", prim=where)
    existing = mesh_prim.GetChild(name)
    if existing and not existing.IsA(UsdGeom.Subset):
        raise InputError(f"cannot define region {name!r}: a {existing.GetTypeName() or 'typeless'} "
                         f"prim of that name exists", prim=where)
    mesh = UsdGeom.Mesh(mesh_prim)
    for other in UsdGeom.Subset.GetGeomSubsets(mesh, UsdGeom.Tokens.face, tokens.REGION_FAMILY):
        shared = np.intersect1d(faces, np.asarray(other.GetIndicesAttr().Get() or [], dtype=np.int64))
        if other.GetPrim().GetName() != name and shared.size:
            raise ConstraintError(f"region {name!r} shares {shared.size} face(s) with region "
                                  f"{other.GetPrim().GetName()!r} (first: {shared[0]})", prim=where)

    subset = UsdGeom.Subset.CreateGeomSubset(mesh, name, UsdGeom.Tokens.face, Vt.IntArray.FromNumpy(
        faces.astype(np.int32)), tokens.REGION_FAMILY)
    if UsdGeom.Subset.GetFamilyType(mesh, tokens.REGION_FAMILY) != UsdGeom.Tokens.partition:
        UsdGeom.Subset.SetFamilyType(mesh, tokens.REGION_FAMILY, UsdGeom.Tokens.nonOverlapping)
    prim = subset.GetPrim()
    prim.ApplyAPI(tokens.REGION_API)
    prim.GetAttribute(tokens.REGION_DENSITY).Set(density)
    return subset


def set_hair_type(mesh_prim: Usd.Prim, name: str, *, fraction: float | None = None,
                  length_mean: float | None = None, length_std_dev: float | None = None,
                  diameter_mean: float | None = None, diameter_std_dev: float | None = None,
                  bends: int | None = None, bend_angle: float | None = None,
                  tip_taper: float | None = None, color=None) -> Usd.Prim:
    """Apply ``HairTypeAPI:<name>`` to a mesh and author the given properties (None = leave as is).

    An instance named like a type of the preset overrides that type's authored properties; any other
    name adds a type.

    Parameters
    ----------
    name : the type's name (``guard``, ``zigzag``, ...), a valid identifier.
    fraction : share of the hairs (>= 0; all types' fractions are normalised together).
    length_mean, length_std_dev : hair length distribution, mm.
    diameter_mean, diameter_std_dev : root diameter distribution, µm.
    bends : number of sharp bends (int); bend_angle : turn of each bend, degrees in 0..180.
    tip_taper : tip diameter / root diameter, 0..1.
    color : (r, g, b) display colour.

    Raises
    ------
    InputError
        The prim is not a Mesh, the name is not a valid instance name, or a value is out of range.
    """
    prim = mesh_prim
    _mesh(prim)
    can = prim.CanApplyAPI(tokens.HAIR_TYPE_API, name)
    if not can:
        raise InputError(f"cannot apply {tokens.HAIR_TYPE_API}:{name}: {can.whyNot}", prim=str(prim.GetPath()))
    given = dict(fraction=fraction, length_mean=length_mean, length_std_dev=length_std_dev,
                 diameter_mean=diameter_mean, diameter_std_dev=diameter_std_dev, bends=bends,
                 bend_angle=bend_angle, tip_taper=tip_taper)
    values = {tokens.hair_type_attr(name, _HAIR_TYPE_SETTINGS[key][0]):
              _checked(prim, key, value, *_HAIR_TYPE_SETTINGS[key][1:])
              for key, value in given.items() if value is not None}
    if color is not None:
        rgb = _checked(prim, "color", color, lambda c: tuple(_finite(x) for x in c),
                       lambda c: len(c) == 3, "three finite numbers (r, g, b)")
        values[tokens.hair_type_attr(name, tokens.HAIR_TYPE_COLOR)] = Gf.Vec3f(*rgb)
    prim.ApplyAPI(tokens.HAIR_TYPE_API, name)
    for attr_name, value in values.items():
        prim.GetAttribute(attr_name).Set(value)
    return prim
