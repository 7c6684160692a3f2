"""USD mesh → :class:`MeshInput`: the triangle mesh, its constraint primvars and settings, as arrays.

This and ``schema/``, ``io/`` and ``pipeline.py`` are the only modules that import ``pxr``.
Every primvar is read flattened (``ComputeFlattened``), so indexed primvars work everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import ConstraintError, InputError, TopologyError
from ..schema import tokens
from .params import HairFieldParams
from .topology import TriMesh, build_trimesh


#: The interpolations each constraint and groom primvar may have; the reader brings every one of them
#: to its primvar's own domain (points, faces or face-vertices), and the validators check the same.
PRIMVAR_INTERPOLATIONS = {
    tokens.VERTEX_CONSTRAINT: ("vertex", "varying", "constant"),
    tokens.FACE_CONSTRAINT: ("uniform", "constant"),
    tokens.EDGE_CONSTRAINT: ("faceVarying", "constant"),
    tokens.EDGE_WEIGHT_PRIMVAR: ("faceVarying", "constant"),
    tokens.DENSITY_PRIMVAR: ("constant", "uniform", "vertex", "varying", "faceVarying"),
}


@dataclass(frozen=True, eq=False)
class RegionSubset:
    """A face subset of family ``hairfield:regions``: ``faces`` are authored face indices."""

    name: str
    path: str
    faces: np.ndarray
    density: float  # hairs/mm²


@dataclass(frozen=True, eq=False)
class MeshInput:
    """Everything the later stages need from one groomed mesh (mesh-local, rest pose).

    Attributes
    ----------
    prim_path : the mesh prim's path.
    mesh : the triangulated rest pose.
    params : the HairFieldAPI uniforms.
    vertex_constraint : (n,) float64, > 0 sink, < 0 source.
    face_constraint : (F,) float64, per authored face, > 0 follows the face's orientation.
    edge_constraint, edge_weight : (K,) float64 per face-vertex (faceVarying encoding of SPEC §2.1).
    density_values, density_interpolation : ``primvars:hairfield:density`` flattened, or None.
    regions : region subsets with their densities.
    hair_types : HairTypeAPI instances: name → {field: value} for the authored fields.
    st : (m, 3, 2) float64 UV of every triangle corner, or None when the mesh has no ``primvars:st``.
    meters_per_unit, up_axis : of the stage.
    point_times : time samples of ``points`` (empty when the mesh does not deform).
    rest_time : the time the rest pose was read at (None = default time).
    density_map : resolved path of ``asset hairfield:densityMap``, or None.
    uses_rest_primvar : the rest pose came from ``primvars:rest``.
    """

    prim_path: str
    mesh: TriMesh
    params: HairFieldParams
    vertex_constraint: np.ndarray
    face_constraint: np.ndarray
    edge_constraint: np.ndarray
    edge_weight: np.ndarray
    density_values: np.ndarray | None
    density_interpolation: str | None
    regions: tuple[RegionSubset, ...]
    hair_types: dict = field(default_factory=dict)
    st: np.ndarray | None = None
    meters_per_unit: float = 0.01
    up_axis: str = "Y"
    point_times: tuple[float, ...] = ()
    rest_time: float | None = None
    density_map: str | None = None
    uses_rest_primvar: bool = False

    @property
    def has_constraints(self) -> bool:
        return bool(np.any(self.vertex_constraint) or np.any(self.face_constraint)
                    or np.any(self.edge_constraint))


def find_groomed_meshes(stage: Usd.Stage) -> list[Usd.Prim]:
    """Every active, loaded Mesh with HairFieldAPI on the composed stage, instance proxies included."""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    return [prim for prim in stage.Traverse(predicate)
            if prim.IsA(UsdGeom.Mesh) and prim.HasAPI(tokens.HAIR_FIELD_API)]


def read_points(prim: Usd.Prim, time) -> np.ndarray:
    """(n, 3) float64 points of a mesh at ``time``; NaN or infinite coordinates are an error."""
    points = UsdGeom.Mesh(prim).GetPointsAttr().Get(time)
    points = np.asarray(points if points is not None else [], dtype=np.float64).reshape(-1, 3)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise InputError(f"points has {int(bad.sum())} non-finite (NaN or inf) entries, "
                         f"first at point {int(np.argmax(bad))}", prim=str(prim.GetPath()))
    return points


def read_mesh_input(prim: Usd.Prim, *, rest_time: float | None = None) -> MeshInput:
    """Read one groomed mesh.

    Parameters
    ----------
    prim : a Mesh with HairFieldAPI.
    rest_time : time code of the rest pose; default: ``primvars:rest`` when authored, else the first
        time sample of ``points`` (the default time for a static mesh).

    Raises
    ------
    InputError, TopologyError, ConstraintError
        With the prim path filled in.
    """
    path = str(prim.GetPath())
    try:
        return _read(prim, rest_time)
    except InputError as exc:
        raise exc.located(prim=path)


def _read(prim: Usd.Prim, rest_time: float | None) -> MeshInput:
    stage = prim.GetStage()
    usd_mesh = UsdGeom.Mesh(prim)
    primvars = UsdGeom.PrimvarsAPI(prim)
    point_times = tuple(usd_mesh.GetPointsAttr().GetTimeSamples())
    if rest_time is None:
        rest_time = point_times[0] if point_times else None
    time = Usd.TimeCode.Default() if rest_time is None else Usd.TimeCode(rest_time)

    points = read_points(prim, time)
    rest = primvars.GetPrimvar("rest")
    uses_rest_primvar = False
    if rest and rest.HasAuthoredValue():
        rest_points = np.asarray(rest.ComputeFlattened(time), dtype=np.float64).reshape(-1, 3)
        if rest_points.shape != points.shape or not np.isfinite(rest_points).all():
            raise ConstraintError(f"primvars:rest must hold one finite point per mesh point "
                                  f"({len(points)})")
        points, uses_rest_primvar = rest_points, True
    counts = usd_mesh.GetFaceVertexCountsAttr().Get(time)
    indices = usd_mesh.GetFaceVertexIndicesAttr().Get(time)
    if not counts or not indices or len(points) == 0:
        raise TopologyError("the mesh is empty (no points or no faces)")
    left_handed = usd_mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    mesh = build_trimesh(points, counts, indices, left_handed=left_handed)

    n_faces, n_face_vertices = mesh.n_faces, len(mesh.face_vertex_indices)
    params = read_params(prim)
    reader = _PrimvarReader(primvars, mesh, time)
    vertex = reader.to_points(tokens.VERTEX_CONSTRAINT)
    face = reader.to_faces(tokens.FACE_CONSTRAINT)
    edge = reader.to_face_vertices(tokens.EDGE_CONSTRAINT)
    edge_weight = reader.to_face_vertices(tokens.EDGE_WEIGHT_PRIMVAR, default=params.edge_weight)
    if np.any(edge_weight < 0):
        raise ConstraintError(f"{tokens.EDGE_WEIGHT_PRIMVAR} has negative weights")

    density_values, density_interpolation = reader.checked(tokens.DENSITY_PRIMVAR)
    if density_interpolation == "varying":  # on a mesh, varying data lives on the points like vertex
        density_interpolation = "vertex"
    if density_values is not None and np.any(density_values < 0):
        raise ConstraintError(f"{tokens.DENSITY_PRIMVAR} has negative densities "
                              f"(min {density_values.min():g} hairs/mm²)")

    st = None
    st_values, st_interpolation = reader.raw(tokens.ST, allow_any=True)
    if st_values is not None:
        st_values = st_values.reshape(-1, 2)
        if st_interpolation in ("vertex", "varying") and len(st_values) == mesh.n_points:
            st = st_values[mesh.triangles]
        elif st_interpolation == "faceVarying" and len(st_values) == n_face_vertices:
            st = st_values[mesh.tri_corner]
        else:
            raise ConstraintError(f"{tokens.ST} has {len(st_values)} values with interpolation "
                                  f"{st_interpolation!r}, which does not match the mesh")

    map_attr = prim.GetAttribute(tokens.DENSITY_MAP)
    density_map = None
    if map_attr and map_attr.HasAuthoredValue():
        asset = map_attr.Get()
        density_map = asset.resolvedPath or asset.path or None

    return MeshInput(
        prim_path=str(prim.GetPath()), mesh=mesh, params=params,
        vertex_constraint=vertex, face_constraint=face, edge_constraint=edge, edge_weight=edge_weight,
        density_values=density_values, density_interpolation=density_interpolation,
        regions=read_regions(prim, n_faces), hair_types=read_hair_types(prim), st=st,
        meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
        up_axis=str(UsdGeom.GetStageUpAxis(stage)), point_times=point_times, rest_time=rest_time,
        density_map=density_map, uses_rest_primvar=uses_rest_primvar)


def read_params(prim: Usd.Prim) -> HairFieldParams:
    """The HairFieldAPI uniforms; unauthored ones take the schema's fallback."""
    defaults = HairFieldParams()

    def value(name, fallback, cast):
        attr = prim.GetAttribute(name)
        got = attr.Get() if attr else None
        return fallback if got is None else cast(got)

    params = HairFieldParams(
        preset=value(tokens.PRESET, defaults.preset, str),
        count=value(tokens.COUNT, defaults.count, int),
        seed=value(tokens.SEED, defaults.seed, int),
        edge_weight=value(tokens.EDGE_WEIGHT, defaults.edge_weight, float),
        lift_angle=value(tokens.LIFT_ANGLE, defaults.lift_angle, float),
        length_scale=value(tokens.LENGTH_SCALE, defaults.length_scale, float),
        region_blend=value(tokens.REGION_BLEND, defaults.region_blend, float),
        root_pattern=value(tokens.ROOT_PATTERN, defaults.root_pattern, str),
        bake_direction_map=value(tokens.BAKE_DIRECTION_MAP, defaults.bake_direction_map, bool),
        direction_map_resolution=value(tokens.DIRECTION_MAP_RESOLUTION,
                                       defaults.direction_map_resolution, int))
    # count, liftAngle, lengthScale, regionBlend and rootPattern are checked by the groom stage, which uses them.
    problems = []
    if not np.isfinite(params.edge_weight) or params.edge_weight < 0:
        problems.append(f"{tokens.EDGE_WEIGHT} must be >= 0 (got {params.edge_weight:g})")
    if not 1 <= params.direction_map_resolution <= 32768:
        problems.append(f"{tokens.DIRECTION_MAP_RESOLUTION} must be within 1..32768 "
                        f"(got {params.direction_map_resolution})")
    if problems:
        raise ConstraintError("; ".join(problems))
    return params


def read_regions(prim: Usd.Prim, n_faces: int) -> tuple[RegionSubset, ...]:
    """Face subsets of family ``hairfield:regions`` that carry HairFieldRegionAPI."""
    regions = []
    for subset in UsdGeom.Subset.GetGeomSubsets(UsdGeom.Imageable(prim), UsdGeom.Tokens.face,
                                                tokens.REGION_FAMILY):
        sub_prim = subset.GetPrim()
        if not sub_prim.HasAPI(tokens.REGION_API):
            continue
        faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        where = str(sub_prim.GetPath())
        if faces.size and (faces.min() < 0 or faces.max() >= n_faces):
            raise ConstraintError(f"region face indices outside 0..{n_faces - 1}", prim=where)
        attr = sub_prim.GetAttribute(tokens.REGION_DENSITY)
        density = attr.Get() if attr else None
        if density is None:  # the schema: a region without density uses the mesh's density
            continue
        if not np.isfinite(density) or density < 0:
            raise ConstraintError(f"negative or non-finite {tokens.REGION_DENSITY} ({density:g} hairs/mm²)",
                                  prim=where)
        regions.append(RegionSubset(sub_prim.GetName(), where, faces, float(density)))
    return tuple(regions)


def read_hair_types(prim: Usd.Prim) -> dict:
    """HairTypeAPI instances: ``{name: {field: value}}`` for the fields that are authored.

    Fields keep their USD type (``bends`` an int, ``color`` a 3-tuple, ``regions`` a tuple of
    strings); the groom stage checks their meaning.
    """
    types = {}
    for schema in prim.GetAppliedSchemas():
        api, _, name = schema.partition(":")
        if api != tokens.HAIR_TYPE_API or not name:
            continue
        values = {}
        for attr in prim.GetAuthoredPropertiesInNamespace([tokens.HAIR_TYPE_NAMESPACE, name]):
            if isinstance(attr, Usd.Attribute) and attr.HasAuthoredValue():
                value = attr.Get()
                values[attr.GetBaseName()] = value if isinstance(value, (int, float, str)) else tuple(value)
        types[name] = values
    return types


class _PrimvarReader:
    """Reads primvars flattened and brings them to points, faces or face-vertices."""

    def __init__(self, primvars: UsdGeom.PrimvarsAPI, mesh: TriMesh, time):
        self.primvars, self.mesh, self.time = primvars, mesh, time

    def raw(self, name: str, *, allow_any: bool = False):
        """(values, interpolation) of an authored primvar, or (None, None)."""
        primvar = self.primvars.GetPrimvar(name.removeprefix("primvars:"))
        if not primvar or not primvar.HasAuthoredValue():
            return None, None
        values = primvar.ComputeFlattened(self.time)
        if values is None:
            return None, None
        values = np.asarray(values, dtype=np.float64)
        if not np.isfinite(values).all():
            raise ConstraintError(f"{name} has non-finite values")
        interpolation = str(primvar.GetInterpolation())
        expected = self.mesh.primvar_sizes
        if not allow_any and len(values) != expected.get(interpolation, -1):
            raise ConstraintError(f"{name} has {len(values)} values but {interpolation} interpolation on "
                                  f"this mesh needs {expected.get(interpolation)}")
        return values, interpolation

    def checked(self, name):
        """(values, interpolation) of an authored primvar whose interpolation is allowed for it."""
        values, interpolation = self.raw(name)
        if values is None:
            return None, None
        allowed = PRIMVAR_INTERPOLATIONS[name]
        if interpolation not in allowed:
            raise ConstraintError(f"{name} has interpolation {interpolation!r}; use "
                                  + " or ".join(repr(a) for a in allowed))
        return values, interpolation

    def to_points(self, name, default=0.0) -> np.ndarray:
        values, interpolation = self.checked(name)
        return self._broadcast(values, interpolation, self.mesh.n_points, default)

    def to_faces(self, name, default=0.0) -> np.ndarray:
        values, interpolation = self.checked(name)
        return self._broadcast(values, interpolation, self.mesh.n_faces, default)

    def to_face_vertices(self, name, default=0.0) -> np.ndarray:
        values, interpolation = self.checked(name)
        return self._broadcast(values, interpolation, len(self.mesh.face_vertex_indices), default)

    @staticmethod
    def _broadcast(values, interpolation, size, default) -> np.ndarray:
        if values is None:
            return np.full(size, float(default))
        if interpolation == "constant":
            return np.full(size, float(values.ravel()[0]))
        return values.astype(np.float64)
