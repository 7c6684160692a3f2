"""The publish-hook check: the package's validators in USD's ``UsdValidation`` registry, and ``validate()``.

Every validator is registered under the keyword ``hairfield`` and named ``usdHairField:<Check>``, so
any tool driving USD's validation framework (``UsdValidation.ValidationContext(keywords=["hairfield"])``)
runs them. :func:`validate` runs them together with USD's own validators and returns every problem it
finds, each with its prim path: it never stops at the first one.

Like ``pipeline.py`` this module sits at the USD end of the flow: it reads the stage with the mesh
stage's readers and hands plain arrays to the numpy stages (topology, presets, density).

Severity: an *error* is input the pipeline refuses or would have to guess about (a primvar of the
wrong size, a negative density, an unknown preset); a *warning* is input the pipeline handles with a
stated fallback (a mesh without constraints, an ``unrestricted`` region family, fractions above 1).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdValidation

from .errors import HairFieldError, InputError
from .groom.budget import check_budget, estimate_hairs
from .groom.presets import PRESETS, resolve_types
from .groom.request import CoatRequest, check_request
from .mesh.read import find_groomed_meshes, read_hair_types, read_mesh_input, read_params, read_points
from .mesh.topology import build_trimesh
from .pipeline import coat_request
from .schema import tokens

ERROR = "error"
WARNING = "warning"

#: USD validators ``validate()`` leaves out: rules for ``.usdz`` packages (an asset being published
#: is not one yet) and shader compliance, which needs the renderers' Sdr shader plugins.
USD_EXCLUDED_KEYWORDS = frozenset({"UsdzValidators"})
USD_EXCLUDED_VALIDATORS = frozenset({"usdShadeValidators:ShaderSdrCompliance"})

_PREFIX = tokens.PLUGIN_NAME + ":"
#: Constraint primvars → the interpolations the mesh stage accepts for them (SPEC §2.1).
_PRIMVAR_DOMAINS = {
    tokens.VERTEX_CONSTRAINT: ("vertex", "varying", "constant"),
    tokens.FACE_CONSTRAINT: ("uniform", "constant"),
    tokens.EDGE_CONSTRAINT: ("faceVarying", "constant"),
    tokens.EDGE_WEIGHT_PRIMVAR: ("faceVarying", "constant"),
    tokens.DENSITY_PRIMVAR: ("constant", "uniform", "vertex", "faceVarying"),
}
#: Primvars whose values must not be negative (hairs/mm², weights).
_NON_NEGATIVE = (tokens.EDGE_WEIGHT_PRIMVAR, tokens.DENSITY_PRIMVAR)


@dataclass(frozen=True)
class Problem:
    """One problem found in a file.

    Attributes
    ----------
    severity : ``"error"`` or ``"warning"``.
    prim : path of the prim it is about (``/`` for the stage itself).
    validator : name of the validator that found it (``usdHairField:ConstraintPrimvars``,
        ``usdGeomValidators:StageMetadataChecker``, ...).
    message : the problem, one line.
    """

    severity: str
    prim: str
    validator: str
    message: str

    @property
    def is_error(self) -> bool:
        return self.severity == ERROR

    def __str__(self) -> str:
        return f"{self.severity}: {self.prim}: {self.message} [{self.validator}]"


# Running the validators -----------------------------------------------------------------------------

def validate(stage_or_path, *, include_usd: bool = True) -> list[Problem]:
    """Every problem of a stage or file: ours (keyword ``hairfield``) and, optionally, USD's own.

    Parameters
    ----------
    stage_or_path : a ``Usd.Stage`` or the path of any USD file (never modified).
    include_usd : also run USD's core validators (stage metadata, composition, geom subsets,
        encapsulation, shading, skinning, ...) except those in :data:`USD_EXCLUDED_KEYWORDS` and
        :data:`USD_EXCLUDED_VALIDATORS`.

    Returns
    -------
    The problems, de-duplicated and sorted by prim path (errors before warnings on one prim).

    Raises
    ------
    InputError
        The file does not exist or USD cannot open it.
    """
    stage = stage_or_path if isinstance(stage_or_path, Usd.Stage) else _open(stage_or_path)
    register_validators()
    registry = UsdValidation.ValidationRegistry()
    metadata = list(registry.GetValidatorMetadataForKeyword(tokens.VALIDATOR_KEYWORD))
    if include_usd:
        metadata += [m for m in registry.GetAllValidatorMetadata()
                     if not m.isSuite and not str(m.name).startswith(_PREFIX)
                     and m.name not in USD_EXCLUDED_VALIDATORS
                     and not USD_EXCLUDED_KEYWORDS.intersection(m.GetKeywords())]
    validators = registry.GetOrLoadValidatorsByName([m.name for m in metadata])
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return sorted({_problem(error) for error in errors},
                  key=lambda p: (p.prim, p.severity != ERROR, p.validator, p.message))


def _open(path) -> Usd.Stage:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InputError("no such file", file=path)
    try:
        stage = Usd.Stage.Open(path)
    except Tf.ErrorException as exc:
        raise InputError(f"USD cannot open it: {_first_line(exc)}", file=path) from None
    if stage is None:
        raise InputError("USD cannot open it", file=path)
    return stage


def _first_line(exc: Exception) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1] if lines else type(exc).__name__


def _problem(error: UsdValidation.ValidationError) -> Problem:
    severity = ERROR if error.GetType() == UsdValidation.ValidationErrorType.Error else WARNING
    return Problem(severity, _site_prim(error), str(error.GetValidator().GetMetadata().name),
                   " ".join(error.GetMessage().split()))


def _site_prim(error: UsdValidation.ValidationError) -> str:
    for site in error.GetSites():
        if site.IsPrim():
            return str(site.GetPrim().GetPath())
        if site.IsProperty():
            return str(site.GetProperty().GetPrimPath())
    return "/"


# Registration ---------------------------------------------------------------------------------------

#: name → (doc, applies to HairFieldAPI prims only, task); filled by ``@_validator`` below.
_VALIDATORS: dict[str, tuple[str, bool, Callable]] = {}


def _validator(check: str, *, groomed_only: bool = True):
    """Register ``fn(prim) -> [(severity, message[, prim_path])]`` as ``usdHairField:<check>``.

    The doc string of ``fn`` becomes the validator's doc; a problem names ``prim_path`` where given
    (a region's GeomSubset), else the prim validated. ``groomed_only`` validators run on Mesh prims
    with HairFieldAPI only. A HairFieldError a reader raises is reported as one error instead of
    escaping into USD's validation loop.
    """
    def decorate(fn):
        name = _PREFIX + check

        def task(prim: Usd.Prim, time_range=None):
            if prim.IsPseudoRoot() or (groomed_only and not _is_groomed(prim)):
                return []
            try:
                found = fn(prim)
            except HairFieldError as exc:
                found = [(ERROR, exc.problem)]
            return [_usd_error(prim, check, *problem) for problem in found]

        _VALIDATORS[name] = (" ".join(fn.__doc__.split()), groomed_only, task)
        return fn
    return decorate


def validator_names() -> tuple[str, ...]:
    """Names of the package's validators, as the registry knows them."""
    return tuple(_VALIDATORS)


def register_validators() -> None:
    """Register the package's validators with USD's ``UsdValidation`` registry (keyword ``hairfield``).

    Safe to call any number of times: a validator already registered is left alone.
    """
    registry = UsdValidation.ValidationRegistry()
    for name, (doc, groomed_only, task) in _VALIDATORS.items():
        if registry.HasValidator(name):
            continue
        schema_types = [tokens.HAIR_FIELD_API_TYPE] if groomed_only else []
        registry.RegisterPrimValidator(
            UsdValidation.ValidatorMetadata(name=name, doc=doc, keywords=[tokens.VALIDATOR_KEYWORD],
                                            schemaTypes=schema_types, isTimeDependent=False),
            task)


def _usd_error(prim: Usd.Prim, check: str, severity: str, message: str,
               path: Sdf.Path | None = None) -> UsdValidation.ValidationError:
    types = UsdValidation.ValidationErrorType
    kind = types.Error if severity == ERROR else types.Warn
    site = UsdValidation.ValidationErrorSite(prim.GetStage(), path or prim.GetPath())
    return UsdValidation.ValidationError(Tf.MakeValidIdentifier(check), kind, [site], message)


def _is_groomed(prim: Usd.Prim) -> bool:
    return prim.IsA(UsdGeom.Mesh) and prim.HasAPI(tokens.HAIR_FIELD_API)


# Our checks: each returns [(severity, message)] for one prim ------------------------------------------

@_validator("SchemaPlacement", groomed_only=False)
def _schema_placement(prim: Usd.Prim):
    """HairFieldAPI and HairTypeAPI apply to Mesh prims only, HairFieldRegionAPI to GeomSubsets of
    family hairfield:regions under a Mesh with HairFieldAPI."""
    found = []
    kind = f"prim of type {prim.GetTypeName()}" if prim.GetTypeName() else "typeless prim"
    applied = [Usd.SchemaRegistry.GetTypeNameAndInstance(s)[0] for s in prim.GetAppliedSchemas()]
    is_mesh = prim.IsA(UsdGeom.Mesh)
    for api in (tokens.HAIR_FIELD_API, tokens.HAIR_TYPE_API):
        if api in applied and not is_mesh:
            found.append((ERROR, f"{api} may only apply to a Mesh, not to a {kind}"))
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
            elif not _is_groomed(prim.GetParent()):
                found.append((WARNING, f"region of a prim without {tokens.HAIR_FIELD_API}: it is ignored"))
    return found


@_validator("MeshTopology")
def _mesh_topology(prim: Usd.Prim):
    """The groomed mesh has finite points and a usable topology (face counts and indices consistent,
    at least one face, no non-manifold edge)."""
    _, points, counts, indices = _mesh_arrays(prim)
    if len(points) == 0 or len(counts) == 0:
        return [(ERROR, "the mesh is empty (no points or no faces)")]
    orientation = UsdGeom.Mesh(prim).GetOrientationAttr().Get()
    build_trimesh(points, counts, indices, left_handed=orientation == UsdGeom.Tokens.leftHanded)
    return []


@_validator("ConstraintPrimvars")
def _constraint_primvars(prim: Usd.Prim):
    """Constraint and density primvars have an allowed interpolation, as many values as it needs on
    this mesh (indexed primvars flattened), finite values, and no negative densities or weights."""
    time, points, counts, indices = _mesh_arrays(prim, check_points=False)
    needs = {"constant": 1, "uniform": len(counts), "vertex": len(points), "varying": len(points),
             "faceVarying": len(indices)}
    primvars = UsdGeom.PrimvarsAPI(prim)
    found = []
    for name, allowed in _PRIMVAR_DOMAINS.items():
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
        if len(values) != needs[interpolation]:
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


@_validator("FieldSettings")
def _field_settings(prim: Usd.Prim):
    """The HairFieldAPI settings are in range (count >= 0, liftAngle in (0, 90] degrees,
    lengthScale > 0, regionBlend >= 0, edgeWeight >= 0, metersPerUnit > 0), the preset is known, and a mesh baking a direction map has primvars:st."""
    found = []
    try:
        params = read_params(prim)
    except HairFieldError as exc:
        # read_params joins every out-of-range setting into one message: report them one by one.
        return [(ERROR, part) for part in exc.problem.split("; ")]
    mm_per_unit = UsdGeom.GetStageMetersPerUnit(prim.GetStage()) * 1000.0
    settings = dict(count=params.count, lift_angle=params.lift_angle, length_scale=params.length_scale,
                    region_blend=params.region_blend, mm_per_unit=mm_per_unit)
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


@_validator("Regions")
def _regions(prim: Usd.Prim):
    """Region subsets (family hairfield:regions) are face subsets with face indices in range, a
    density >= 0 and HairFieldRegionAPI, in a partition or nonOverlapping family (unrestricted and
    overlapping regions are warnings)."""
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


@_validator("HairTypes")
def _hair_types(prim: Usd.Prim):
    """HairTypeAPI instances have fractions in 0..1, positive lengths and diameters, bends >= 0 and
    only known fields; a new type sets lengthMean and diameterMean; the fractions of the preset with
    its overrides sum to at most 1 (above: a warning, they are normalised)."""
    overrides = read_hair_types(prim)
    if not overrides:
        return []
    preset = read_params(prim).preset if _readable_params(prim) else None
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


@_validator("Coverage")
def _coverage(prim: Usd.Prim):
    """The mesh, and each of its connected components, carries at least one constraint; where none
    does, the field falls back to the stage's down direction along the surface (a warning)."""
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


@_validator("HairBudget")
def _hair_budget(prim: Usd.Prim):
    """The number of hairs (hairfield:count, or density × area in mm² through the stage's
    metersPerUnit) fits the groom stage's memory budget."""
    source = _mesh_input(prim)
    if source is None:
        return []
    request = coat_request(source, method="field", max_hairs=None)
    try:
        # Bad settings, types or densities are other validators' findings, not budget problems.
        check_request(request)
        types = resolve_types(request.preset, request.hair_types)
        hairs = estimate_hairs(source.mesh, request)
    except HairFieldError:
        return []
    check_budget(hairs, request, types)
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


def _readable_params(prim: Usd.Prim) -> bool:
    try:
        read_params(prim)
    except HairFieldError:
        return False
    return True
