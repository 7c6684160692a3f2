"""USD mesh → :class:`MeshInput`: the triangle mesh, its constraint primvars and settings, as arrays.

The mesh stage reads USD; the stages after it, ``field/`` and ``groom/``, work on its arrays and
never import ``pxr``.
Every value is checked against its rule (``schema.rules``). Each reader raises its first problem,
or, given a ``problems`` list, appends every problem to it and reads on with the schema's fallback
where a value breaks its rule: the validators read through the same functions in that mode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import ConstraintError, InputError, TopologyError
from ..schema import rules, tokens
from .params import HairFieldParams
from .primvars import PrimvarReader
from .topology import TriMesh, build_trimesh, primvar_sizes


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
    def rest_code(self) -> Usd.TimeCode:
        """The ``Usd.TimeCode`` the rest pose was read at."""
        return Usd.TimeCode.Default() if self.rest_time is None else Usd.TimeCode(self.rest_time)

    @property
    def has_constraints(self) -> bool:
        return bool(np.any(self.vertex_constraint) or np.any(self.face_constraint)
                    or np.any(self.edge_constraint))


def find_groomed_meshes(stage: Usd.Stage) -> list[Usd.Prim]:
    """Every active, loaded Mesh with HairFieldAPI on the composed stage, instance proxies included."""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    return [prim for prim in stage.Traverse(predicate)
            if prim.IsA(UsdGeom.Mesh) and prim.HasAPI(tokens.HAIR_FIELD_API)]


def authors_influences(prim: Usd.Prim) -> bool:
    """The mesh authors joint influences (``primvars:skel:jointIndices``: it is meant to be skinned)."""
    influences = prim.GetAttribute("primvars:skel:jointIndices")
    return bool(influences and influences.HasAuthoredValue())


def authors_skin_binding(prim: Usd.Prim) -> bool:
    """The mesh authors any of UsdSkel's binding: joint influences, or ``skel:skeleton`` on it or an
    ancestor (what UsdSkel inherits a skeleton from). Read without UsdSkel, which a static coat's run
    need not load: False means ``mesh.skel.read_skin_binding`` would find no binding."""
    if authors_influences(prim):
        return True
    while prim and not prim.IsPseudoRoot():
        skeleton = prim.GetRelationship("skel:skeleton")
        if skeleton and skeleton.GetTargets():
            return True
        prim = prim.GetParent()
    return False


def read_points(prim: Usd.Prim, time, *, problems: list | None = None) -> np.ndarray:
    """(n, 3) float64 points of a mesh at ``time``; NaN or infinite coordinates are an error."""
    points = UsdGeom.Mesh(prim).GetPointsAttr().Get(time)
    points = np.asarray(points if points is not None else [], dtype=np.float64).reshape(-1, 3)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        rules.report(InputError(f"points has {int(bad.sum())} non-finite (NaN or inf) entries, "
                                f"first at point {int(np.argmax(bad))}", prim=str(prim.GetPath())), problems)
    return points


@dataclass(frozen=True, eq=False)
class RestPose:
    """The mesh as authored at its rest time, before triangulation.

    Attributes
    ----------
    time : the ``Usd.TimeCode`` the rest pose is read at.
    rest_time : that time as a number (None = default time).
    point_times : time samples of ``points`` (empty when the mesh does not deform).
    points : (n, 3) float64, ``primvars:rest`` where authored.
    counts, indices : (F,) and (K,) int64 ``faceVertexCounts`` and ``faceVertexIndices``.
    uses_rest_primvar : the points came from ``primvars:rest``.
    """

    time: Usd.TimeCode
    rest_time: float | None
    point_times: tuple[float, ...]
    points: np.ndarray
    counts: np.ndarray
    indices: np.ndarray
    uses_rest_primvar: bool

    @property
    def primvar_sizes(self) -> dict[str, int]:
        """Values a primvar of each interpolation holds on this mesh."""
        return primvar_sizes(len(self.points), len(self.counts), len(self.indices))


def read_rest_pose(prim: Usd.Prim, rest_time: float | None = None, *,
                   problems: list | None = None) -> RestPose:
    """The rest pose: ``primvars:rest`` when authored, else ``points`` at ``rest_time`` (default: the
    first time sample of ``points``, the default time for a static mesh), and the topology then.

    Raises
    ------
    InputError, ConstraintError, TopologyError
        Non-finite points, a ``primvars:rest`` that does not fit, an empty mesh (unless collecting).
    """
    usd_mesh = UsdGeom.Mesh(prim)
    point_times = tuple(usd_mesh.GetPointsAttr().GetTimeSamples())
    if rest_time is None:
        rest_time = point_times[0] if point_times else None
    time = Usd.TimeCode.Default() if rest_time is None else Usd.TimeCode(rest_time)
    points = read_points(prim, time, problems=problems)
    rest = UsdGeom.PrimvarsAPI(prim).GetPrimvar(tokens.primvar_base(tokens.REST))
    uses_rest_primvar = False
    if rest and rest.HasAuthoredValue():
        rest_points = np.asarray(rest.ComputeFlattened(time), dtype=np.float64).reshape(-1, 3)
        if rest_points.shape != points.shape or not np.isfinite(rest_points).all():
            rules.report(ConstraintError(f"{tokens.REST} must hold one finite point per mesh point "
                                         f"({len(points)})"), problems)
        else:
            points, uses_rest_primvar = rest_points, True
    counts = np.asarray(usd_mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(usd_mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    if not len(counts) or not len(indices) or len(points) == 0:
        rules.report(TopologyError("the mesh is empty (no points or no faces)"), problems)
    return RestPose(time, rest_time, point_times, points, counts, indices, uses_rest_primvar)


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
    pose = read_rest_pose(prim, rest_time)
    left_handed = UsdGeom.Mesh(prim).GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    mesh = build_trimesh(pose.points, pose.counts, pose.indices, left_handed=left_handed)

    params = read_params(prim)
    reader = PrimvarReader(prim, mesh.primvar_sizes, pose.time)
    vertex = reader.to_domain(tokens.VERTEX_CONSTRAINT)
    face = reader.to_domain(tokens.FACE_CONSTRAINT)
    edge = reader.to_domain(tokens.EDGE_CONSTRAINT)
    edge_weight = reader.to_domain(tokens.EDGE_WEIGHT_PRIMVAR, default=params.edge_weight)
    density_values, density_interpolation = reader.read(tokens.DENSITY_PRIMVAR)
    if density_interpolation == "varying":  # on a mesh, varying data lives on the points like vertex
        density_interpolation = "vertex"

    return MeshInput(
        prim_path=str(prim.GetPath()), mesh=mesh, params=params,
        vertex_constraint=vertex, face_constraint=face, edge_constraint=edge, edge_weight=edge_weight,
        density_values=density_values, density_interpolation=density_interpolation,
        regions=read_regions(prim, mesh.n_faces), hair_types=read_hair_types(prim),
        st=_read_st(reader, mesh), meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
        up_axis=str(UsdGeom.GetStageUpAxis(stage)), point_times=pose.point_times,
        rest_time=pose.rest_time, density_map=_density_map(prim),
        uses_rest_primvar=pose.uses_rest_primvar)


def _read_st(reader: PrimvarReader, mesh: TriMesh) -> np.ndarray | None:
    """(m, 3, 2) UV of every triangle corner, or None when the mesh has no ``primvars:st``."""
    st_values, st_interpolation = reader.raw(tokens.ST)
    if st_values is None:
        return None
    st_values = st_values.reshape(-1, 2)
    if st_interpolation in ("vertex", "varying") and len(st_values) == mesh.n_points:
        return st_values[mesh.triangles]
    if st_interpolation == "faceVarying" and len(st_values) == len(mesh.face_vertex_indices):
        return st_values[mesh.tri_corner]
    raise ConstraintError(f"{tokens.ST} has {len(st_values)} values with interpolation "
                          f"{st_interpolation!r}, which does not match the mesh")


def _density_map(prim: Usd.Prim) -> str | None:
    """Resolved path of ``hairfield:densityMap``, or None."""
    map_attr = prim.GetAttribute(tokens.DENSITY_MAP)
    if not (map_attr and map_attr.HasAuthoredValue()):
        return None
    asset = map_attr.Get()
    return asset.resolvedPath or asset.path or None


def read_setting(prim: Usd.Prim, key: str, *, problems: list | None = None):
    """One HairFieldAPI setting (a key of ``rules.FIELD_SETTINGS``) checked against its rule: the
    authored value, the schema's fallback where none is authored, None where it breaks its rule
    (collecting)."""
    rule = rules.FIELD_SETTINGS[key]
    attr = prim.GetAttribute(rule.name)
    got = attr.Get() if attr else None
    if got is None:
        return getattr(HairFieldParams(), key)
    return rule.check(got, problems=problems)


def read_params(prim: Usd.Prim, *, problems: list | None = None) -> HairFieldParams:
    """The HairFieldAPI uniforms, each checked against its rule; unauthored ones (and, collecting,
    bad ones) take the schema's fallback."""
    defaults = HairFieldParams()
    values = {key: read_setting(prim, key, problems=problems) for key in rules.FIELD_SETTINGS}
    return HairFieldParams(**{key: getattr(defaults, key) if value is None else value
                              for key, value in values.items()})


def read_regions(prim: Usd.Prim, n_faces: int, *, problems: list | None = None
                 ) -> tuple[RegionSubset, ...]:
    """Face subsets of family ``hairfield:regions`` that carry HairFieldRegionAPI and a density.

    A region without ``hairfield:density`` is left out: its faces use the mesh's density (the
    schema's rule). Collecting, a region with a problem is left out too.
    """
    regions = []
    for subset in UsdGeom.Subset.GetGeomSubsets(UsdGeom.Imageable(prim), UsdGeom.Tokens.face,
                                                tokens.REGION_FAMILY):
        sub_prim = subset.GetPrim()
        if not sub_prim.HasAPI(tokens.REGION_API):
            continue
        name, where = sub_prim.GetName(), str(sub_prim.GetPath())
        faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        outside = (faces < 0) | (faces >= n_faces)
        if outside.any():
            rules.report(ConstraintError(f"region {name!r} has {int(outside.sum())} face indices outside "
                                         f"0..{n_faces - 1} (first: {int(faces[outside][0])})",
                                         prim=where), problems)
            continue
        attr = sub_prim.GetAttribute(tokens.REGION_DENSITY)
        density = attr.Get() if attr else None
        if density is None:
            continue
        density = rules.REGION_DENSITY.check(density, problems=problems, prim=where)
        if density is not None:
            regions.append(RegionSubset(name, where, faces, float(density)))
    return tuple(regions)


def read_hair_types(prim: Usd.Prim, *, problems: list | None = None) -> dict:
    """HairTypeAPI instances: ``{name: {field: value}}`` for the fields that are authored.

    Fields keep their USD type (``bends`` an int, ``color`` a 3-tuple, ``regions`` a tuple of
    strings); each known field is checked against its rule (``rules.HAIR_TYPE``); unknown fields
    are the groom stage's to refuse. Collecting, a field that breaks its rule is left out.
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
                value = value if isinstance(value, (int, float, str)) else tuple(value)
                rule = rules.HAIR_TYPE.get(attr.GetBaseName())
                if rule is None or rule.problem(value) is None:
                    values[attr.GetBaseName()] = value
                else:
                    rule.check(value, attr.GetName(), problems=problems)
        types[name] = values
    return types
