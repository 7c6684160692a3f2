"""Hair on UsdSkel rigs (SPEC §10), checked with USD's own skinning: UsdSkel.BakeSkinning."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

import usd_hairfield
from usd_hairfield.errors import ConstraintError
from usd_hairfield.mesh.geometry import normalize_rows
from usd_hairfield.mesh.read import read_mesh_input
from usd_hairfield.mesh.frames import skin_frames
from usd_scenes import read_curves
from skel_rig import ELBOW_X, arm_rig, baked_stage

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
    triangle = _triangle_of(source.mesh, corners)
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


def _triangle_of(mesh, corners):
    """Index into mesh.triangles of every root's triangle (given as point indices)."""
    n = mesh.n_points

    def encode(triangles):
        a, b, c = np.sort(triangles, axis=1).T.astype(np.int64)
        return (a * n + b) * n + c

    keys = encode(mesh.triangles)
    order = np.argsort(keys)
    return order[np.searchsorted(keys[order], encode(corners))]


def test_usd_skel_validators_pass_on_the_groomed_arm(groomed_arm):
    problems = usd_hairfield.validate(groomed_arm.groomed_layer)
    assert not [p for p in problems if p.is_error], problems
    assert not [p for p in problems if "Skel" in p.validator], problems
