"""Hair on UsdSkel rigs (SPEC §10), checked with USD's own skinning: UsdSkel.BakeSkinning."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

import usd_hairfield
from usd_hairfield.errors import ConstraintError
from usd_hairfield.mesh.geometry import normalize_rows
from usd_hairfield.mesh.read import read_mesh_input
from usd_hairfield.mesh.frames import skin_frames
from usd_scenes import read_curves, sphere_asset
from skel_rig import ELBOW_X, arm_rig, baked_stage, root_triangles

FRAMES = 4
EDGE = 0.24  # the arm's edges: 10 / 40 along, 2π · 0.6 / 16 around


@pytest.fixture(scope="module")
def groomed_arm(tmp_path_factory):
    folder = tmp_path_factory.mktemp("arm")
    return usd_hairfield.process(arm_rig(folder / "arm.usda", frames=FRAMES))


def _skin_and_hair(stage, time):
    """World-space skin points and (roots, first segments, root triangles, weights) of the hair."""
    skin = UsdGeom.Mesh(stage.GetPrimAtPath("/Arm/Geo/Skin"))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Arm/Geo/Skin_hair/curves"))

    def world(prim, points):
        matrix = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time))
        return points @ matrix[:3, :3] + matrix[3, :3]

    skin_points = world(skin, np.asarray(skin.GetPointsAttr().Get(time), dtype=np.float64))
    hair_points = world(curves, np.asarray(curves.GetPointsAttr().Get(time), dtype=np.float64))
    counts = np.asarray(curves.GetCurveVertexCountsAttr().Get())
    starts = np.cumsum(counts) - counts
    return skin_points, hair_points[starts], hair_points[starts + 1] - hair_points[starts]


def test_hair_is_bound_to_the_arms_skeleton_with_its_roots_influences(groomed_arm):
    stage = Usd.Stage.Open(str(groomed_arm.groomed_layer))
    curves = stage.GetPrimAtPath("/Arm/Geo/Skin_hair/curves")
    binding = UsdSkel.BindingAPI(curves)
    assert curves.HasAPI(UsdSkel.BindingAPI)
    assert binding.GetSkeletonRel().GetTargets() == ["/Arm/Skel"]
    assert binding.GetJointIndicesPrimvar().GetInterpolation() == UsdGeom.Tokens.vertex
    assert binding.GetJointIndicesPrimvar().GetElementSize() == 2
    weights = np.asarray(binding.GetJointWeightsPrimvar().Get()).reshape(-1, 2)
    indices = np.asarray(binding.GetJointIndicesPrimvar().Get()).reshape(-1, 2)
    data = read_curves(groomed_arm.groomed_layer, "/Arm/Geo/Skin_hair/curves")
    assert len(weights) == len(data["points"]) == data["counts"].sum()
    assert np.allclose(weights.sum(axis=1), 1.0, atol=1e-6)
    # every point of a hair carries its root's influences; past the elbow's blend only the elbow moves it
    owner = np.repeat(np.arange(len(data["counts"])), data["counts"])
    assert np.all(weights == weights[data["starts"]][owner])
    assert np.all(indices == indices[data["starts"]][owner])
    elbow = np.sum(np.where(indices == 1, weights, 0.0), axis=1)[data["starts"]]
    roots_x = data["points"][data["starts"], 0]
    assert np.allclose(elbow[roots_x > 6.0], 1.0) and np.allclose(elbow[roots_x < 4.0], 0.0)
    middle = np.abs(roots_x - 5.0) < 0.3  # inside the blend: shared, as the skin is there
    assert middle.any() and np.all((elbow[middle] > 0.1) & (elbow[middle] < 0.9))
    # no per-frame data: UsdSkel deforms the hair
    assert UsdGeom.BasisCurves(curves).GetPointsAttr().GetTimeSamples() == []


def test_usd_skinning_carries_every_root_with_the_skin_and_keeps_the_hairs_angle(groomed_arm):
    stage = baked_stage(groomed_arm.groomed_layer)
    data = read_curves(groomed_arm.groomed_layer, "/Arm/Geo/Skin_hair/curves")
    corners = data["hairfield:rootTriangle"].astype(np.int64)
    weights = data["hairfield:rootBarycentric"].astype(np.float64)
    groomed = Usd.Stage.Open(str(groomed_arm.groomed_layer))
    source = read_mesh_input(groomed.GetPrimAtPath("/Arm/Geo/Skin"))
    triangle = root_triangles(source.mesh, corners)
    rest_x = np.einsum("hc,hc->h", weights, source.mesh.points[corners][:, :, 0])
    blended = np.abs(rest_x - ELBOW_X) < 0.5 + EDGE
    angles = []
    for time in range(1, FRAMES + 1):
        skin, roots, segment = _skin_and_hair(stage, time)
        on_skin = np.einsum("hc,hcd->hd", weights, skin[corners])
        gap = np.linalg.norm(roots - on_skin, axis=1)
        # exact where one joint moves the skin; blending influences inside the elbow is not exact
        assert gap[~blended].max() < 1e-5 and gap.max() < 0.15 * EDGE, (time, gap.max())
        _, frame = skin_frames(source.mesh.with_points(skin), triangle, weights)
        cosine = np.sum(normalize_rows(segment) * frame[:, 2], axis=1)
        angles.append(np.degrees(np.arcsin(np.clip(cosine, -1, 1))))
    tip = skin[-1]
    assert tip[1] > 4.0, "the elbow bent: the hand went up"
    change = np.abs(np.array(angles[1:]) - angles[0])
    assert change[:, ~blended].max() < 0.5 and np.median(change[:, blended]) < 5.0


def test_usd_skel_validators_pass_on_the_groomed_arm(groomed_arm):
    problems = usd_hairfield.validate(groomed_arm.groomed_layer)
    assert not [p for p in problems if p.is_error], problems
    assert not [p for p in problems if "Skel" in p.validator], problems


def _roots_follow_the_baked_skin(result, frames, tolerance):
    stage = baked_stage(result.groomed_layer)
    data = read_curves(result.groomed_layer, "/Arm/Geo/Skin_hair/curves")
    corners, weights = data["hairfield:rootTriangle"].astype(np.int64), data["hairfield:rootBarycentric"]
    clear = np.abs(_rest_x(result, corners, weights) - ELBOW_X) > 0.5 + EDGE
    for time in range(1, frames + 1):
        skin, roots, _ = _skin_and_hair(stage, time)
        gap = np.linalg.norm(roots - np.einsum("hc,hcd->hd", weights, skin[corners]), axis=1)
        assert gap[clear].max() < tolerance, (time, gap[clear].max())
    return stage


def _rest_x(result, corners, weights):
    stage = Usd.Stage.Open(str(result.input_path))
    points = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Arm/Geo/Skin")).GetPointsAttr().Get(), dtype=np.float64)
    return np.einsum("hc,hc->h", weights, points[corners][:, :, 0])


def test_blend_shapes_move_the_hair_with_the_skin(tmp_path):
    result = usd_hairfield.process(arm_rig(tmp_path / "arm.usda", count=800, blend_shape=True))
    stage = Usd.Stage.Open(str(result.groomed_layer))
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Arm/Geo/Skin_hair/curves"))
    assert list(binding.GetBlendShapesAttr().Get()) == ["bulge"]
    shape = UsdSkel.BlendShape(stage.GetPrimAtPath(binding.GetBlendShapeTargetsRel().GetTargets()[0]))
    assert shape and len(shape.GetOffsetsAttr().Get()) == len(shape.GetPointIndicesAttr().Get()) > 0
    baked = _roots_follow_the_baked_skin(result, 4, 1e-4)
    skin = UsdGeom.Mesh(baked.GetPrimAtPath("/Arm/Geo/Skin"))
    swollen = np.asarray(skin.GetPointsAttr().Get(4)) - np.asarray(skin.GetPointsAttr().Get(1))
    assert np.abs(swollen).max() > 1.0  # the arm both bent and swelled


def test_blend_shape_inbetweens_move_the_hair_as_usd_moves_the_skin(tmp_path):
    result = usd_hairfield.process(arm_rig(tmp_path / "arm.usda", count=800, frames=5, blend_shape=True,
                                           inbetween=True))
    stage = Usd.Stage.Open(str(result.groomed_layer))
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Arm/Geo/Skin_hair/curves"))
    shape = UsdSkel.BlendShape(stage.GetPrimAtPath(binding.GetBlendShapeTargetsRel().GetTargets()[0]))
    (half,) = shape.GetInbetweens()
    assert half.GetAttr().GetBaseName() == "half" and half.GetWeight() == 0.5
    assert len(half.GetOffsets()) == len(shape.GetPointIndicesAttr().Get())
    # frames 2 and 4 (weights 1/4, 3/4) fall between the in-between and its neighbours
    baked = _roots_follow_the_baked_skin(result, 5, 1e-4)
    skin = UsdGeom.Mesh(baked.GetPrimAtPath("/Arm/Geo/Skin"))
    shifted = np.asarray(skin.GetPointsAttr().Get(3)) - np.asarray(skin.GetPointsAttr().Get(1))
    assert np.abs(shifted).max() > 1.0  # the arm bent and swelled through the in-between
    problems = usd_hairfield.validate(result.groomed_layer)
    assert not [p for p in problems if p.is_error or "Skel" in p.validator], problems


def test_baked_skinning_follows_blend_shape_inbetweens(tmp_path):
    result = usd_hairfield.process(arm_rig(tmp_path / "arm.usda", count=800, frames=5, blend_shape=True,
                                           inbetween=True), bake_skinning=True)
    _roots_follow_the_baked_skin(result, 5, 1e-4)


def test_constant_influences_and_the_meshs_own_joint_order(tmp_path):
    result = usd_hairfield.process(arm_rig(tmp_path / "arm.usda", count=500, influences="constant",
                                           joints_on_mesh=True))
    stage = Usd.Stage.Open(str(result.groomed_layer))
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Arm/Geo/Skin_hair/curves"))
    assert list(binding.GetJointsAttr().Get()) == ["shoulder/elbow", "shoulder"]
    assert set(binding.GetJointIndicesPrimvar().Get()) == {0}
    _roots_follow_the_baked_skin(result, 4, 1e-4)


def test_a_skeleton_bound_on_an_ancestor_is_inherited_by_the_mesh_and_its_hair(tmp_path):
    source = arm_rig(tmp_path / "arm.usda", count=500)
    stage = Usd.Stage.Open(str(source))
    UsdSkel.BindingAPI(stage.GetPrimAtPath("/Arm/Geo/Skin")).GetSkeletonRel().ClearTargets(True)
    UsdSkel.BindingAPI.Apply(stage.GetPrimAtPath("/Arm/Geo")).CreateSkeletonRel().SetTargets(["/Arm/Skel"])
    stage.GetRootLayer().Save()
    result = usd_hairfield.process(source)
    groomed = Usd.Stage.Open(str(result.groomed_layer))
    curves = UsdSkel.BindingAPI(groomed.GetPrimAtPath("/Arm/Geo/Skin_hair/curves"))
    assert curves.GetSkeletonRel().GetTargets() == ["/Arm/Skel"]
    _roots_follow_the_baked_skin(result, 4, 1e-4)


def _edit_rig(path, edit):
    stage = Usd.Stage.Open(str(path))
    edit(UsdSkel.BindingAPI(stage.GetPrimAtPath("/Arm/Geo/Skin")))
    stage.GetRootLayer().Save()
    return path


def test_influences_naming_more_joints_than_the_skeleton_has_are_an_error(tmp_path):
    def three_joints(binding):
        indices = np.array(binding.GetJointIndicesPrimvar().Get())
        indices[-1] = 2
        binding.GetJointIndicesPrimvar().Set(indices)

    source = _edit_rig(arm_rig(tmp_path / "arm.usda", count=200), three_joints)
    with pytest.raises(ConstraintError, match="name joint 2 .* has 2 joints") as error:
        usd_hairfield.process(source)
    assert "/Arm/Geo/Skin" in str(error.value)
    assert not (tmp_path / "arm.hair.usdc").exists()


def test_weights_that_do_not_sum_to_one_are_renormalised_with_a_warning(tmp_path, caplog):
    def doubled(binding):
        binding.GetJointWeightsPrimvar().Set(np.asarray(binding.GetJointWeightsPrimvar().Get()) * 2)

    source = _edit_rig(arm_rig(tmp_path / "arm.usda", count=300), doubled)
    result = usd_hairfield.process(source)
    assert "do not sum to 1" in caplog.text and "/Arm/Geo/Skin" in caplog.text
    stage = Usd.Stage.Open(str(result.groomed_layer))
    weights = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Arm/Geo/Skin_hair/curves")).GetJointWeightsPrimvar()
    assert np.allclose(np.asarray(weights.Get()).reshape(-1, 2).sum(axis=1), 1.0, atol=1e-6)


def test_influences_without_a_skeleton_are_an_error_naming_the_mesh(tmp_path, capsys):
    from usd_hairfield.cli import main

    source = _edit_rig(arm_rig(tmp_path / "arm.usda", count=200), lambda b: b.GetSkeletonRel().ClearTargets(True))
    assert main(["process", str(source)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/Arm/Geo/Skin: the mesh has skel:jointIndices but no skel:skeleton" in err[0]


def test_an_inbetween_with_the_wrong_number_of_offsets_is_an_error_naming_the_mesh(tmp_path):
    def short(binding):
        shape = UsdSkel.BlendShape(binding.GetPrim().GetStage().GetPrimAtPath("/Arm/Geo/Skin/bulge"))
        shape.GetInbetween("half").SetOffsets(np.zeros((3, 3), dtype=np.float32))

    source = _edit_rig(arm_rig(tmp_path / "arm.usda", count=200, blend_shape=True, inbetween=True), short)
    with pytest.raises(ConstraintError, match="inbetweens:half has 3 offsets") as error:
        usd_hairfield.process(source)
    assert "/Arm/Geo/Skin" in str(error.value)
    assert not (tmp_path / "arm.hair.usdc").exists()


def test_only_a_rigged_mesh_loads_usd_skel(tmp_path):
    """A static coat's run never loads UsdSkel (its start-up is part of every run's time); the rigged
    arm's does, and binds its hair (the tests above)."""
    code = ("import sys, usd_hairfield; usd_hairfield.process(sys.argv[1], sys.argv[2]); "
            "print('pxr.UsdSkel' in sys.modules)")
    root = Path(__file__).resolve().parents[1]

    def loads_usd_skel(source):
        done = subprocess.run([sys.executable, "-c", code, str(source), str(tmp_path / f"{source.stem}.hair.usdc")],
                              capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(root)}, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout.split()[-1] == "True"

    assert not loads_usd_skel(sphere_asset(tmp_path / "ball.usda", count=300))
    assert loads_usd_skel(arm_rig(tmp_path / "arm.usda", frames=2))
