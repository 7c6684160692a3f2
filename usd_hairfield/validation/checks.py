"""The checks behind the package's validators: each takes one prim and returns its problems.

A check returns ``[(severity, message)]`` or ``[(severity, message, prim_path)]`` where the problem is
about another prim than the one checked (a region's GeomSubset). Each reads the stage through the
mesh stage's own readers in their "collect every problem" mode and applies the rules of the stage
that uses the value (``schema.rules``, topology, presets, groom request, budget), so that what passes
here is what the pipeline accepts and a problem reads as the pipeline would refuse it. The rules
themselves, as the registry shows them, are ``CHECKS`` in :mod:`usd_hairfield.validation`.
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import BudgetError, HairFieldError
from ..field.balance import imbalance_messages
from ..field.combs import with_combs
from ..field.constraints import authored_constraints
from ..groom.budget import check_budget, estimate_hairs
from ..groom.presets import resolve_types
from ..groom.request import CoatRequest, check_request, coat_request
from ..io.density_map import painted_density_scale
from ..mesh.combs import read_combs
from ..mesh.primvars import PrimvarReader
from ..mesh.read import (read_hair_types, read_mesh_input, read_params, read_regions, read_rest_pose,
                         read_setting)
from ..mesh.topology import build_trimesh
from ..schema import rules, tokens
from . import ERROR, WARNING


def _errors(problems: list, prim: Usd.Prim | None = None) -> list:
    """The problems a reader collected as findings; those about another prim name it."""
    here = str(prim.GetPath()) if prim else None
    return [(ERROR, p.problem) if p.prim in (None, here) else (ERROR, p.problem, p.prim) for p in problems]


def is_groomed(prim: Usd.Prim) -> bool:
    """A Mesh with HairFieldAPI: the prims the pipeline grooms."""
    return prim.IsA(UsdGeom.Mesh) and prim.HasAPI(tokens.HAIR_FIELD_API)


def schema_placement(prim: Usd.Prim):
    """``usdHairField:SchemaPlacement`` (its rule: ``CHECKS['SchemaPlacement']`` in the package)."""
    found = []
    kind = f"prim of type {prim.GetTypeName()}" if prim.GetTypeName() else "typeless prim"
    applied = [Usd.SchemaRegistry.GetTypeNameAndInstance(s)[0] for s in prim.GetAppliedSchemas()]
    is_mesh = prim.IsA(UsdGeom.Mesh)
    for api in (tokens.HAIR_FIELD_API, tokens.HAIR_TYPE_API):
        if api in applied and not is_mesh:
            found.append((ERROR, f"{api} may only apply to a Mesh, not to a {kind}"))
    if prim.IsInstanceProxy() and is_groomed(prim):
        found.append((ERROR, "the groomed mesh is inside an instance, where no hair can be authored; "
                             "groom the prototype's asset or make the instance non-instanceable"))
    if tokens.HAIR_TYPE_API in applied and is_mesh and tokens.HAIR_FIELD_API not in applied:
        found.append((WARNING, f"{tokens.HAIR_TYPE_API} without {tokens.HAIR_FIELD_API}: "
                               f"the mesh is not groomed, its hair types are ignored"))
    if tokens.REGION_API in applied:
        if not prim.IsA(UsdGeom.Subset):
            found.append((ERROR, f"{tokens.REGION_API} may only apply to a GeomSubset, not to a {kind}"))
        else:
            family = UsdGeom.Subset(prim).GetFamilyNameAttr().Get()
            if family != tokens.REGION_FAMILY:
                found.append((WARNING, f"{tokens.REGION_API} on a subset of family {family!r}: only "
                                       f"family {tokens.REGION_FAMILY!r} is read, this region is ignored"))
            elif not is_groomed(prim.GetParent()):
                found.append((WARNING, f"region of a prim without {tokens.HAIR_FIELD_API}: it is ignored"))
    return found


def mesh_topology(prim: Usd.Prim):
    """``usdHairField:MeshTopology`` (its rule: ``CHECKS['MeshTopology']`` in the package)."""
    problems = []
    pose = read_rest_pose(prim, problems=problems)
    if not problems:
        orientation = UsdGeom.Mesh(prim).GetOrientationAttr().Get()
        build_trimesh(pose.points, pose.counts, pose.indices,
                      left_handed=orientation == UsdGeom.Tokens.leftHanded)
    return _errors(problems, prim)


def constraint_primvars(prim: Usd.Prim):
    """``usdHairField:ConstraintPrimvars`` (its rule: ``CHECKS['ConstraintPrimvars']`` in the package)."""
    pose = read_rest_pose(prim, problems=[])   # the pose's own problems are MeshTopology's
    problems = []
    reader = PrimvarReader(prim, pose.primvar_sizes, pose.time, problems=problems)
    for name in rules.PRIMVARS:
        reader.read(name)
    return _errors(problems, prim)


def field_settings(prim: Usd.Prim):
    """``usdHairField:FieldSettings`` (its rule: ``CHECKS['FieldSettings']`` in the package)."""
    problems = []
    params = read_params(prim, problems=problems)
    found = _errors(problems, prim)
    try:
        check_request(CoatRequest(mm_per_unit=UsdGeom.GetStageMetersPerUnit(prim.GetStage()) * 1000.0))
    except HairFieldError as exc:
        found.append((ERROR, exc.problem))
    has_st = UsdGeom.PrimvarsAPI(prim).HasPrimvar(tokens.primvar_base(tokens.ST))
    if params.bake_direction_map and not has_st:
        found.append((WARNING, f"{tokens.BAKE_DIRECTION_MAP} is on but the mesh has no {tokens.ST}: "
                               f"no direction map can be baked"))
    return found


def regions(prim: Usd.Prim):
    """``usdHairField:Regions`` (its rule: ``CHECKS['Regions']`` in the package)."""
    imageable = UsdGeom.Imageable(prim)
    subsets = UsdGeom.Subset.GetGeomSubsets(imageable, familyName=tokens.REGION_FAMILY)
    if not subsets:
        return []
    n_faces = len(UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get() or [])
    problems = []
    read_regions(prim, n_faces, problems=problems)   # face indices and densities, as the pipeline reads them
    found = _errors(problems, prim)
    family_type = str(UsdGeom.Subset.GetFamilyType(imageable, tokens.REGION_FAMILY))
    if family_type == UsdGeom.Tokens.unrestricted:
        found.append((WARNING, f"family {tokens.REGION_FAMILY!r} is unrestricted: make it nonOverlapping "
                               f"or partition so that every face has one density"))
    seen = np.zeros(n_faces, dtype=np.int64)
    for subset in subsets:
        name, where = subset.GetPrim().GetName(), subset.GetPrim().GetPath()
        element = subset.GetElementTypeAttr().Get()
        if element != UsdGeom.Tokens.face:
            found.append((ERROR, f"region {name!r} has elementType {element!r}; regions are face "
                                 f"subsets", where))
            continue
        faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        seen += np.bincount(np.unique(faces[(faces >= 0) & (faces < n_faces)]), minlength=n_faces)
        if not subset.GetPrim().HasAPI(tokens.REGION_API):
            found.append((WARNING, f"region {name!r} has no {tokens.REGION_API}: it is ignored", where))
            continue
        attr = subset.GetPrim().GetAttribute(tokens.REGION_DENSITY)
        if (attr.Get() if attr else None) is None:
            found.append((WARNING, f"region {name!r} has no {tokens.REGION_DENSITY}: its faces use the "
                                   f"mesh's density", where))
    shared = np.flatnonzero(seen > 1)
    if shared.size:
        found.append((WARNING if family_type == UsdGeom.Tokens.unrestricted else ERROR,
                      f"{shared.size} faces lie in more than one region (first: face {int(shared[0])}); "
                      f"the later region's density wins there"))
    return found


def hair_types(prim: Usd.Prim):
    """``usdHairField:HairTypes`` (its rule: ``CHECKS['HairTypes']`` in the package)."""
    problems = []
    overrides = read_hair_types(prim, problems=problems)
    if not overrides:
        return []
    found = _errors(problems, prim)
    preset = read_setting(prim, "preset", problems=[])   # None when bad: FieldSettings reports why
    if preset is None:
        return found
    for name, values in overrides.items():
        if any(p.problem.startswith(tokens.hair_type_attr(name, "")) for p in problems):
            continue   # reported above; what is left of the type would give misleading findings
        try:
            resolve_types(preset, {name: values})
        except HairFieldError as exc:
            found.append((ERROR, exc.problem))
    if found:
        return found
    try:
        types = resolve_types(preset, overrides)
    except HairFieldError as exc:
        return [(ERROR, exc.problem)]
    total = sum(t.fraction for t in types if not t.regions)
    if total > 1.0 + 1e-6:
        found.append((WARNING, f"the fractions of preset {preset!r} with the {tokens.HAIR_TYPE_API} "
                               f"overrides sum to {total:.4g} > 1; they are normalised"))
    return found


def coverage(prim: Usd.Prim):
    """``usdHairField:Coverage`` (its rule: ``CHECKS['Coverage']`` in the package)."""
    source = _mesh_input(prim)
    if source is None:
        return []
    try:
        strokes = read_combs(prim, source.rest_code)
    except HairFieldError:
        strokes = ()   # the Combs validator reports why
    combed = with_combs(authored_constraints(source), source.mesh, strokes, 1.0)[1]
    if not source.has_constraints and combed is None:
        return [(WARNING, "the mesh has no constraints: the field falls back to the stage's "
                          "down direction along the surface")]
    mesh = source.mesh
    constrained = np.zeros(mesh.n_components, dtype=bool)
    constrained[mesh.vertex_component[source.vertex_constraint != 0]] = True
    faces = np.flatnonzero(source.face_constraint)
    constrained[mesh.triangle_component[np.isin(mesh.tri_face, faces)]] = True
    constrained[mesh.vertex_component[mesh.face_vertex_indices[source.edge_constraint != 0]]] = True
    if combed is not None:
        constrained[mesh.vertex_component[mesh.edges[combed.edge_weight > 0, 0]]] = True
    used = np.zeros(mesh.n_components, dtype=bool)
    used[mesh.triangle_component] = True
    free = np.flatnonzero(used & ~constrained)
    if free.size == 0:
        return []
    first_point = int(np.argmax(mesh.vertex_component == free[0]))
    return [(WARNING, f"{free.size} of {int(used.sum())} connected components have no constraint "
                      f"(first: the one with point {first_point}); they get the fallback direction")]


def combs(prim: Usd.Prim):
    """``usdHairField:Combs`` (its rule: ``CHECKS['Combs']`` in the package)."""
    problems = []
    pose = read_rest_pose(prim, problems=[])
    strokes = read_combs(prim, pose.time, problems=problems)
    found = _errors(problems, prim)
    source = _mesh_input(prim)
    if strokes and source is not None:
        _, _, far = with_combs(authored_constraints(source), source.mesh, strokes, source.params.comb_weight)
        found += [(WARNING, message) for message in far]
    return found


def balance(prim: Usd.Prim):
    """``usdHairField:Balance`` (its rule: ``CHECKS['Balance']`` in the package)."""
    source = _mesh_input(prim)
    if source is None:
        return []
    return [(WARNING, message) for message in imbalance_messages(source.mesh, authored_constraints(source))]


def hair_budget(prim: Usd.Prim):
    """``usdHairField:HairBudget`` (its rule: ``CHECKS['HairBudget']`` in the package)."""
    source = _mesh_input(prim)
    if source is None:
        return []
    request = coat_request(source, method="field", max_hairs=None,
                           density_scale=painted_density_scale(source))
    try:
        # Bad settings, types or densities are other validators' findings, not budget problems.
        check_request(request)
        types = resolve_types(request.preset, request.hair_types)
        hairs = estimate_hairs(source.mesh, request)
    except HairFieldError:
        return []
    try:
        check_budget(hairs, request, types)
    except BudgetError as exc:
        return [(ERROR, exc.problem)]
    return []


# The pipeline's reading -------------------------------------------------------------------------

def _mesh_input(prim: Usd.Prim):
    """The pipeline's reading of the mesh, or None where it fails (another validator reports why)."""
    try:
        return read_mesh_input(prim)
    except HairFieldError:
        return None
