"""The checks behind the package's validators: each takes one prim and returns its problems.

A check returns ``[(severity, message)]`` or ``[(severity, message, prim_path)]`` where the problem is
about another prim than the one checked (a region's GeomSubset). Each reads the stage with the mesh
stage's readers and applies the rules of the stage that uses the value (topology, presets, groom
request, budget), so that what passes here is what the pipeline accepts. The rules themselves, as
the registry shows them, are ``CHECKS`` in :mod:`usd_hairfield.validation`.
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import BudgetError, HairFieldError
from ..groom.budget import check_budget, estimate_hairs
from ..groom.presets import PRESETS, resolve_types
from ..groom.request import CoatRequest, check_request, coat_request
from ..io.density_map import painted_density_scale
from ..mesh.read import (PRIMVAR_INTERPOLATIONS, read_hair_types, read_mesh_input, read_params,
                         read_points)
from ..mesh.topology import build_trimesh, primvar_sizes
from ..schema import tokens
from . import ERROR, WARNING

#: Constraint primvars → the interpolations the mesh stage accepts for them (SPEC §2.1).
#: Primvars whose values must not be negative (hairs/mm², weights).
_NON_NEGATIVE = (tokens.EDGE_WEIGHT_PRIMVAR, tokens.DENSITY_PRIMVAR)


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
    _, points, counts, indices = _mesh_arrays(prim)
    if len(points) == 0 or len(counts) == 0:
        return [(ERROR, "the mesh is empty (no points or no faces)")]
    orientation = UsdGeom.Mesh(prim).GetOrientationAttr().Get()
    build_trimesh(points, counts, indices, left_handed=orientation == UsdGeom.Tokens.leftHanded)
    return []


def constraint_primvars(prim: Usd.Prim):
    """``usdHairField:ConstraintPrimvars`` (its rule: ``CHECKS['ConstraintPrimvars']`` in the package)."""
    time, points, counts, indices = _mesh_arrays(prim, check_points=False)
    needs = primvar_sizes(len(points), len(counts), len(indices))
    primvars = UsdGeom.PrimvarsAPI(prim)
    found = []
    for name, allowed in PRIMVAR_INTERPOLATIONS.items():
        primvar = primvars.GetPrimvar(name.removeprefix("primvars:"))
        if not primvar or not primvar.HasAuthoredValue():
            continue
        interpolation = str(primvar.GetInterpolation())
        if interpolation not in allowed:
            found.append((ERROR, f"{name} has interpolation {interpolation!r}; use "
                                 + " or ".join(repr(a) for a in allowed)))
        raw = primvar.ComputeFlattened(time)
        if raw is None:
            found.append((ERROR, f"{name} cannot be flattened (its indices refer to missing values)"))
            continue
        values = np.asarray(raw, dtype=np.float64).ravel()
        if len(values) != needs.get(interpolation, len(values)):
            found.append((ERROR, f"{name} has {len(values)} values but {interpolation} interpolation "
                                 f"needs {needs[interpolation]}"))
        bad = ~np.isfinite(values)
        if bad.any():
            found.append((ERROR, f"{name} has {int(bad.sum())} non-finite (NaN or inf) values, "
                                 f"first at element {int(np.argmax(bad))}"))
        if name in _NON_NEGATIVE and np.any(values < 0):
            found.append((ERROR, f"{name} has {int((values < 0).sum())} negative values "
                                 f"(min {values[values < 0].min():g})"))
    return found


def field_settings(prim: Usd.Prim):
    """``usdHairField:FieldSettings`` (its rule: ``CHECKS['FieldSettings']`` in the package)."""
    found = []
    try:
        params = read_params(prim)
    except HairFieldError as exc:
        # read_params joins every out-of-range setting into one message: report them one by one.
        return [(ERROR, part) for part in exc.problem.split("; ")]
    mm_per_unit = UsdGeom.GetStageMetersPerUnit(prim.GetStage()) * 1000.0
    settings = dict(count=params.count, lift_angle=params.lift_angle, length_scale=params.length_scale,
                    region_blend=params.region_blend, mm_per_unit=mm_per_unit,
                    root_pattern=params.root_pattern)
    for key, value in settings.items():
        # One setting at a time against the groom stage's own rules, so that every bad one is listed.
        try:
            check_request(CoatRequest(**{key: value}))
        except HairFieldError as exc:
            found.append((ERROR, exc.problem))
    if params.preset not in PRESETS:
        found.append((ERROR, f"unknown {tokens.PRESET} {params.preset!r} (known: {', '.join(PRESETS)})"))
    has_st = UsdGeom.PrimvarsAPI(prim).HasPrimvar(tokens.ST.removeprefix("primvars:"))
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
    found = []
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
        outside = (faces < 0) | (faces >= n_faces)
        if outside.any():
            found.append((ERROR, f"region {name!r} has {int(outside.sum())} face indices outside "
                                 f"0..{n_faces - 1} (first: {int(faces[outside][0])})", where))
        seen += np.bincount(np.unique(faces[~outside]), minlength=n_faces)
        if not subset.GetPrim().HasAPI(tokens.REGION_API):
            found.append((WARNING, f"region {name!r} has no {tokens.REGION_API}: it is ignored", where))
            continue
        attr = subset.GetPrim().GetAttribute(tokens.REGION_DENSITY)
        density = attr.Get() if attr else None
        if density is None:
            found.append((ERROR, f"region {name!r} has no {tokens.REGION_DENSITY}", where))
        elif not np.isfinite(density) or density < 0:
            found.append((ERROR, f"region {name!r} has {tokens.REGION_DENSITY} {density:g}; "
                                 f"it must be >= 0 hairs/mm²", where))
    shared = np.flatnonzero(seen > 1)
    if shared.size:
        found.append((WARNING if family_type == UsdGeom.Tokens.unrestricted else ERROR,
                      f"{shared.size} faces lie in more than one region (first: face {int(shared[0])}); "
                      f"the later region's density wins there"))
    return found


def hair_types(prim: Usd.Prim):
    """``usdHairField:HairTypes`` (its rule: ``CHECKS['HairTypes']`` in the package)."""
    overrides = read_hair_types(prim)
    if not overrides:
        return []
    try:
        preset = read_params(prim).preset
    except HairFieldError:
        preset = None  # FieldSettings reports why
    found = []
    for name, values in overrides.items():
        fraction = values.get("fraction")
        if fraction is not None and not 0.0 <= fraction <= 1.0:
            found.append((ERROR, f"{tokens.hair_type_attr(name, 'fraction')} is {fraction:g}; "
                                 f"a fraction lies in 0..1"))
        elif preset in PRESETS:
            try:
                resolve_types(preset, {name: values})
            except HairFieldError as exc:
                found.append((ERROR, exc.problem))
    if found or preset not in PRESETS:
        return found
    try:
        types = resolve_types(preset, overrides)
    except HairFieldError as exc:
        return [(ERROR, exc.problem)]
    total = sum(t.fraction for t in types if not t.regions)
    if total > 1.0 + 1e-6:
        found.append((WARNING, f"the fractions of preset {preset!r} with the HairTypeAPI overrides sum to "
                               f"{total:.4g} > 1; they are normalised"))
    return found


def coverage(prim: Usd.Prim):
    """``usdHairField:Coverage`` (its rule: ``CHECKS['Coverage']`` in the package)."""
    source = _mesh_input(prim)
    if source is None:
        return []
    if not source.has_constraints:
        return [(WARNING, "the mesh has no constraints: the field falls back to the stage's "
                          "down direction along the surface")]
    mesh = source.mesh
    constrained = np.zeros(mesh.n_components, dtype=bool)
    constrained[mesh.vertex_component[source.vertex_constraint != 0]] = True
    faces = np.flatnonzero(source.face_constraint)
    constrained[mesh.triangle_component[np.isin(mesh.tri_face, faces)]] = True
    constrained[mesh.vertex_component[mesh.face_vertex_indices[source.edge_constraint != 0]]] = True
    used = np.zeros(mesh.n_components, dtype=bool)
    used[mesh.triangle_component] = True
    free = np.flatnonzero(used & ~constrained)
    if free.size == 0:
        return []
    first_point = int(np.argmax(mesh.vertex_component == free[0]))
    return [(WARNING, f"{free.size} of {int(used.sum())} connected components have no constraint "
                      f"(first: the one with point {first_point}); they get the fallback direction")]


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


# Readers shared by the checks ------------------------------------------------------------------------

def _mesh_arrays(prim: Usd.Prim, *, check_points: bool = True):
    """(time, points (n, 3), faceVertexCounts (F,), faceVertexIndices (K,)) at the rest time the
    pipeline uses (the first time sample of points, else the default time)."""
    mesh = UsdGeom.Mesh(prim)
    samples = mesh.GetPointsAttr().GetTimeSamples()
    time = Usd.TimeCode(samples[0]) if samples else Usd.TimeCode.Default()
    if check_points:
        points = read_points(prim, time)
    else:
        points = np.asarray(mesh.GetPointsAttr().Get(time) or [], dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    return time, points, counts, indices


def _mesh_input(prim: Usd.Prim):
    """The pipeline's reading of the mesh, or None where it fails (another validator reports why)."""
    try:
        return read_mesh_input(prim)
    except HairFieldError:
        return None
