"""The publish-hook validators: a good asset passes, each broken asset fails with the right validator
naming the prim, warnings are not errors, and USD's own validators run too."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import usd_hairfield  # noqa: F401  (registers the schema plugin before pxr builds its registry)
from pxr import Sdf, Usd, UsdGeom, UsdValidation, Vt

from usd_hairfield.errors import InputError
from usd_hairfield import authoring
from usd_hairfield.schema import tokens
from usd_hairfield.validation import Problem, register_validators, validate, validator_names

MESH = "/Asset/Body"


def _plane(nx=3, ny=2, offset=0.0):
    """A grid of nx × ny unit quads in z = 0 (scene units), shifted by ``offset`` along x."""
    xs, ys = np.meshgrid(np.arange(nx + 1) + offset, np.arange(ny + 1))
    points = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    v0 = (j * (nx + 1) + i).ravel()
    quads = np.stack([v0, v0 + 1, v0 + nx + 2, v0 + nx + 1], axis=1)
    return points, np.full(len(quads), 4), quads.ravel()


def good_asset(meters_per_unit=0.01):
    """A well-formed asset: a 3 × 2 plane (12 points, 6 faces) with a source, a vortex and a region."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Asset").GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, MESH)
    points, counts, indices = _plane()
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32)))
    mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))
    prim = mesh.GetPrim()
    authoring.apply_hair_field(prim, preset="mouse")
    authoring.set_vertex_constraints(prim, {0: -1.0})
    authoring.set_face_constraints(prim, {4: 1.0})
    authoring.add_region(prim, "back", [0, 1, 2], 63.2)
    authoring.add_region(prim, "belly", [3, 4], 59.6)
    return stage, prim


def _primvar(prim, name, values, interpolation, indices=None):
    primvar = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(name.removeprefix("primvars:"),
                                                      Sdf.ValueTypeNames.FloatArray, interpolation)
    primvar.SetInterpolation(interpolation)
    primvar.Set(Vt.FloatArray(list(map(float, values))))
    if indices is not None:
        primvar.SetIndices(Vt.IntArray(list(indices)))


def errors_of(stage, validator):
    return [p for p in validate(stage, include_usd=False) if p.is_error and p.validator == validator]


def test_good_asset_has_no_problems_ours_or_usds():
    stage, _ = good_asset()
    assert validate(stage) == []


def test_problem_renders_as_one_line():
    problem = Problem("error", MESH, "usdHairField:ConstraintPrimvars", "x has 10 values")
    assert str(problem) == "error: /Asset/Body: x has 10 values [usdHairField:ConstraintPrimvars]"
    assert problem.is_error and not Problem("warning", "/", "v", "m").is_error


# Each broken asset: (what to break, validator, prim it names, words of the message) ---------------

def _wrong_size(stage, prim):
    _primvar(prim, tokens.VERTEX_CONSTRAINT, [1.0] * 10, "vertex")


def _wrong_interpolation(stage, prim):
    _primvar(prim, tokens.FACE_CONSTRAINT, [0.0] * 24, "faceVarying")


def _bad_indexed(stage, prim):
    _primvar(prim, tokens.EDGE_CONSTRAINT, [0.0, 1.0], "faceVarying", indices=[0, 1, 1])


def _nan_constraint(stage, prim):
    _primvar(prim, tokens.VERTEX_CONSTRAINT, [np.nan] + [0.0] * 11, "vertex")


def _negative_density_primvar(stage, prim):
    _primvar(prim, tokens.DENSITY_PRIMVAR, [60.0] * 5 + [-1.0], "uniform")


def _api_on_xform(stage, prim):
    stage.DefinePrim("/Asset/Rig", "Xform").ApplyAPI(tokens.HAIR_FIELD_API)


def _region_api_on_mesh(stage, prim):
    prim.ApplyAPI(tokens.REGION_API)


def _region_out_of_range(stage, prim):
    UsdGeom.Subset(stage.GetPrimAtPath(MESH + "/belly")).GetIndicesAttr().Set(Vt.IntArray([3, 4, 9]))


def _negative_region_density(stage, prim):
    stage.GetPrimAtPath(MESH + "/back").GetAttribute(tokens.REGION_DENSITY).Set(-5.0)


def _region_without_density(stage, prim):
    stage.GetPrimAtPath(MESH + "/back").GetAttribute(tokens.REGION_DENSITY).Clear()


def _overlapping_regions(stage, prim):
    UsdGeom.Subset(stage.GetPrimAtPath(MESH + "/belly")).GetIndicesAttr().Set(Vt.IntArray([2, 3]))


def _fraction_above_one(stage, prim):
    authoring.set_hair_type(prim, "guard", fraction=1.5)


def _new_type_without_sizes(stage, prim):
    authoring.set_hair_type(prim, "bristle", fraction=0.1)


def _unknown_preset(stage, prim):
    prim.GetAttribute(tokens.PRESET).Set("cat")


def _lift_angle(stage, prim):
    prim.GetAttribute(tokens.LIFT_ANGLE).Set(120.0)


def _huge_count(stage, prim):
    prim.GetAttribute(tokens.COUNT).Set(1_000_000_000)


def _huge_density(stage, prim):
    # 6 m² of skin at mouse densities: about 3.7e8 hairs.
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)


def _nan_point(stage, prim):
    points = UsdGeom.Mesh(prim).GetPointsAttr()
    values = np.array(points.Get(), dtype=np.float32)
    values[5, 1] = np.nan
    points.Set(Vt.Vec3fArray.FromNumpy(values))


def _non_manifold(stage, prim):
    mesh = UsdGeom.Mesh(prim)
    # Two fins on the boundary edge 0–1: three faces share it.
    mesh.GetPointsAttr().Set(Vt.Vec3fArray(list(mesh.GetPointsAttr().Get()) + [(0, 0, 1), (1, 0, -1)]))
    mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray(list(mesh.GetFaceVertexCountsAttr().Get()) + [3, 3]))
    mesh.GetFaceVertexIndicesAttr().Set(
        Vt.IntArray(list(mesh.GetFaceVertexIndicesAttr().Get()) + [0, 1, 12, 1, 0, 13]))


BROKEN = [
    (_wrong_size, "ConstraintPrimvars", MESH,
     "vertexConstraint has 10 values but vertex interpolation needs 12"),
    (_wrong_interpolation, "ConstraintPrimvars", MESH, "faceConstraint has interpolation 'faceVarying'"),
    (_bad_indexed, "ConstraintPrimvars", MESH,
     "edgeConstraint has 3 values but faceVarying interpolation needs 24"),
    (_nan_constraint, "ConstraintPrimvars", MESH, "1 non-finite"),
    (_negative_density_primvar, "ConstraintPrimvars", MESH, "density has 1 negative densities (min -1)"),
    (_api_on_xform, "SchemaPlacement", "/Asset/Rig", "HairFieldAPI may only apply to a Mesh"),
    (_region_api_on_mesh, "SchemaPlacement", MESH, "HairFieldRegionAPI may only apply to a GeomSubset"),
    (_region_out_of_range, "Regions", MESH + "/belly", "1 face indices outside 0..5 (first: 9)"),
    (_negative_region_density, "Regions", MESH + "/back",
     "hairfield:density is negative (-5); it must be a number >= 0 hairs/mm²"),
    (_overlapping_regions, "Regions", MESH, "1 faces lie in more than one region (first: face 2)"),
    (_new_type_without_sizes, "HairTypes", MESH, "needs lengthMean and diameterMean"),
    (_unknown_preset, "FieldSettings", MESH, "hairfield:preset is 'cat'; it must be one of mouse, grass"),
    (_lift_angle, "FieldSettings", MESH, "hairfield:liftAngle is 120; it must be an angle in (0, 90] degrees"),
    (_huge_count, "HairBudget", MESH, "the coat would have 1,000,000,000 hairs"),
    (_huge_density, "HairBudget", MESH, "over the memory budget of 4.0 GiB; set hairfield:count"),
    (_nan_point, "MeshTopology", MESH, "non-finite"),
    (_non_manifold, "MeshTopology", MESH, "non-manifold edge between points 0 and 1"),
]


@pytest.mark.parametrize("breaks, check, prim, words", BROKEN, ids=[b[0].__name__[1:] for b in BROKEN])
def test_broken_asset_fails_with_the_right_validator(breaks, check, prim, words):
    stage, mesh = good_asset()
    breaks(stage, mesh)
    found = errors_of(stage, "usdHairField:" + check)
    assert [p.prim for p in found if words in p.message] == [prim], found


def test_every_problem_is_collected_not_just_the_first():
    stage, mesh = good_asset()
    for breaks in (_wrong_size, _wrong_interpolation, _negative_region_density, _unknown_preset,
                   _api_on_xform):
        breaks(stage, mesh)
    errors = [p for p in validate(stage, include_usd=False) if p.is_error]
    assert {(p.validator.split(":")[1], p.prim) for p in errors} == {
        ("ConstraintPrimvars", MESH), ("Regions", MESH + "/back"), ("FieldSettings", MESH),
        ("SchemaPlacement", "/Asset/Rig")}
    assert len([p for p in errors if p.validator.endswith("ConstraintPrimvars")]) == 2


def test_indexed_constraints_are_read_flattened():
    stage, mesh = good_asset()
    _primvar(mesh, tokens.VERTEX_CONSTRAINT, [0.0, -1.0], "vertex", indices=[1] + [0] * 11)
    _primvar(mesh, tokens.DENSITY_PRIMVAR, [60.0], "constant")
    assert validate(stage) == []


# Warnings: the pipeline has a fallback, so they never fail a publish ------------------------------

def _no_constraints(stage, prim):
    for name in (tokens.VERTEX_CONSTRAINT, tokens.FACE_CONSTRAINT):
        prim.GetAttribute(name).Clear()


def _free_component(stage, prim):
    """A second, unconstrained plane in the same mesh (an eyeball, say)."""
    mesh = UsdGeom.Mesh(prim)
    points, counts, indices = _plane(offset=10.0)
    old = np.asarray(mesh.GetPointsAttr().Get())
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.concatenate([old, points]).astype(np.float32)))
    mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray([4] * 12))
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.concatenate(
        [np.asarray(mesh.GetFaceVertexIndicesAttr().Get()), indices + len(old)]).astype(np.int32)))
    _primvar(prim, tokens.VERTEX_CONSTRAINT, [-1.0] + [0.0] * 23, "vertex")
    _primvar(prim, tokens.FACE_CONSTRAINT, [0.0] * 12, "uniform")


def _bake_without_st(stage, prim):
    prim.GetAttribute(tokens.BAKE_DIRECTION_MAP).Set(True)


def _unrestricted_regions(stage, prim):
    UsdGeom.Subset.SetFamilyType(UsdGeom.Imageable(prim), tokens.REGION_FAMILY, UsdGeom.Tokens.unrestricted)
    _overlapping_regions(stage, prim)


def _fractions_sum_above_one(stage, prim):
    authoring.set_hair_type(prim, "awl", fraction=0.9)


def _hair_type_on_ungroomed_mesh(stage, prim):
    other = UsdGeom.Mesh.Define(stage, "/Asset/Eye").GetPrim()
    other.ApplyAPI(tokens.HAIR_TYPE_API, "guard")


WARNED = [
    (_no_constraints, "Coverage", MESH, "the mesh has no constraints"),
    (_free_component, "Coverage", MESH, "1 of 2 connected components have no constraint (first: the one "
                                        "with point 12)"),
    (_bake_without_st, "FieldSettings", MESH, "no primvars:st"),
    (_unrestricted_regions, "Regions", MESH, "is unrestricted"),
    (_fractions_sum_above_one, "HairTypes", MESH, "sum to 1.657 > 1"),
    # Processing normalises the fractions, so one above 1 is no error (issue 11: the rules agree).
    (_fraction_above_one, "HairTypes", MESH, "sum to 2.478 > 1"),
    # The schema: a region without a density uses the mesh's.
    (_region_without_density, "Regions", MESH + "/back", "has no hairfield:density: its faces use"),
    (_hair_type_on_ungroomed_mesh, "SchemaPlacement", "/Asset/Eye", "HairTypeAPI without HairFieldAPI"),
]


@pytest.mark.parametrize("breaks, check, prim, words", WARNED, ids=[w[0].__name__[1:] for w in WARNED])
def test_warnings_name_the_prim_and_are_not_errors(breaks, check, prim, words):
    stage, mesh = good_asset()
    breaks(stage, mesh)
    problems = validate(stage)
    assert not [p for p in problems if p.is_error], problems
    assert [(p.severity, p.prim) for p in problems
            if p.validator == "usdHairField:" + check and words in p.message] == [("warning", prim)]


# The registry and USD's own validators ---------------------------------------------------------------

def test_registry_knows_our_validators_by_keyword_after_import():
    script = ("import usd_hairfield\n"
              "from pxr import UsdValidation\n"
              "registry = UsdValidation.ValidationRegistry()\n"
              "for m in registry.GetValidatorMetadataForKeyword('hairfield'):\n"
              "    print(m.name, bool(m.doc.strip()))\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parent.parent).stdout.split()
    assert sorted(zip(out[::2], out[1::2])) == sorted((name, "True") for name in validator_names())


def test_registering_twice_is_safe():
    register_validators()
    register_validators()
    registry = UsdValidation.ValidationRegistry()
    names = [m.name for m in registry.GetValidatorMetadataForKeyword(tokens.VALIDATOR_KEYWORD)]
    assert sorted(names) == sorted(validator_names())
    assert len(names) == 10


def test_usd_validation_context_runs_ours_by_keyword():
    stage, mesh = good_asset()
    _wrong_size(stage, mesh)
    errors = UsdValidation.ValidationContext(keywords=[tokens.VALIDATOR_KEYWORD]).Validate(stage)
    assert [(e.GetIdentifier(), e.GetType()) for e in errors] == [
        ("usdHairField:ConstraintPrimvars.ConstraintPrimvars", UsdValidation.ValidationErrorType.Error)]


def test_groomed_mesh_inside_an_instance_is_an_error():
    stage, _ = good_asset()
    instance = stage.DefinePrim("/Shot/Mouse", "Xform")
    instance.GetReferences().AddInternalReference("/Asset")
    instance.SetInstanceable(True)
    found = [p for p in validate(stage, include_usd=False) if p.is_error]
    assert [(p.validator, p.prim) for p in found] == [("usdHairField:SchemaPlacement", "/Shot/Mouse/Body")]
    assert "inside an instance" in found[0].message


def test_usd_validators_run_too():
    stage, _ = good_asset()
    layer = stage.GetRootLayer()
    layer.ClearDefaultPrim()
    for key in ("metersPerUnit", "upAxis"):
        layer.pseudoRoot.ClearInfo(key)
    found = {(p.validator, p.prim) for p in validate(stage) if p.is_error}
    assert {("usdGeomValidators:StageMetadataChecker", "/"),
            ("usdValidation:StageMetadataChecker", "/")} <= found
    assert not [p for p in validate(stage, include_usd=False) if p.is_error]


def test_usd_subset_family_validator_runs_on_regions():
    stage, mesh = good_asset()
    _overlapping_regions(stage, mesh)
    assert any(p.validator == "usdGeomValidators:SubsetFamilies" and p.prim == MESH for p in validate(stage))


def test_files_are_validated_and_unreadable_ones_raise_input_error(tmp_path):
    stage, mesh = good_asset()
    _wrong_size(stage, mesh)
    path = tmp_path / "asset.usda"
    stage.GetRootLayer().Export(str(path))
    assert [p.validator for p in validate(path) if p.is_error] == ["usdHairField:ConstraintPrimvars"]
    with pytest.raises(InputError, match="no such file"):
        validate(tmp_path / "missing.usda")
    (tmp_path / "garbage.usda").write_text("#usda 1.0\n(\n this is not usd\n")
    with pytest.raises(InputError, match="garbage.usda: not a readable USD file"):
        validate(tmp_path / "garbage.usda")


# The example publish hook ------------------------------------------------------------------------------

HOOK = Path(__file__).resolve().parent.parent / "examples" / "publish_hook.py"


def _hook(path):
    return subprocess.run([sys.executable, str(HOOK), str(path)], capture_output=True, text=True,
                          cwd=path.parent)


def test_publish_hook_refuses_errors_and_processes_a_clean_asset(tmp_path):
    stage, mesh = good_asset()
    good = tmp_path / "good.usda"
    stage.GetRootLayer().Export(str(good))
    _wrong_size(stage, mesh)
    bad = tmp_path / "bad.usda"
    stage.GetRootLayer().Export(str(bad))

    refused = _hook(bad)
    assert refused.returncode == 1, refused.stderr
    assert refused.stdout.splitlines() == [
        "error: /Asset/Body: primvars:hairfield:vertexConstraint has 10 values but vertex interpolation "
        "needs 12 [usdHairField:ConstraintPrimvars]",
        f"publish refused: 1 error(s) in {bad}"]
    assert not (tmp_path / "bad.hair.usdc").exists()

    published = _hook(good)
    assert published.returncode == 0, published.stderr
    written = [tmp_path / "good.hair.usdc", tmp_path / "good.groomed.usda"]
    assert [f"wrote {path}" for path in written] == published.stdout.splitlines()[-2:]
    # SPEC §5: what the pipeline writes passes USD's validators and ours.
    assert [validate(path) for path in written] == [[], []]

    missing = _hook(tmp_path / "missing.usda")
    assert missing.returncode == 2 and "missing.usda: no such file" in missing.stderr
