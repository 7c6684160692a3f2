"""A UsdSkel test rig on disk: a two-joint arm (a cylinder 10 units long) whose elbow bends 90°.

``/Arm`` is a SkelRoot holding the Skeleton ``/Arm/Skel`` (joints ``shoulder`` at the origin and
``shoulder/elbow`` at x = 5), its animation ``/Arm/Skel/Anim`` (the elbow turns about +Z from 0° on
the first frame to 90° on the last) and the mesh ``/Arm/Geo/Skin`` under a translated Xform, bound
with vertex influences (two per point, blended over the elbow) and a ``geomBindTransform``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from usd_hairfield import authoring
from usd_scenes import new_stage

LENGTH, RADIUS = 10.0, 0.6
ELBOW_X = 5.0
#: The geomBindTransform of the skin: the mesh's points are authored 1 unit lower than where they
#: are bound (a common export artefact), so a reader that ignores it puts the hair off the skin.
BIND_OFFSET = (0.0, 1.0, 0.0)
#: The Xform above the mesh (inside the SkelRoot): UsdSkel ignores it (skinning is in skeleton
#: space), the hair must too.
GEO_OFFSET = (0.0, 0.0, 2.0)


def cylinder(rings: int = 41, sides: int = 16):
    """Points (rings·sides, 3) along +X from 0 to LENGTH and quad faces, with closed-off caps left open."""
    x = np.linspace(0.0, LENGTH, rings)
    angle = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    points = np.stack([np.repeat(x, sides), RADIUS * np.tile(np.cos(angle), rings),
                       RADIUS * np.tile(np.sin(angle), rings)], axis=1)
    ring, side = np.meshgrid(np.arange(rings - 1), np.arange(sides), indexing="ij")
    a = ring * sides + side
    b = ring * sides + (side + 1) % sides
    faces = np.stack([a, a + sides, b + sides, b], axis=-1).reshape(-1, 4)
    return points, faces


def elbow_weights(x: np.ndarray, blend: float = 1.0) -> np.ndarray:
    """(n,) weight of the elbow joint: 0 before the elbow, 1 after, a linear blend ``blend`` wide."""
    return np.clip((x - (ELBOW_X - blend / 2)) / blend, 0.0, 1.0)


def arm_rig(path: Path, *, count: int = 2000, frames: int = 4, influences: str = "vertex",
            blend_shape: bool = False, inbetween: bool = False, joints_on_mesh: bool = False) -> Path:
    """Write the arm rig to ``path`` (see the module docstring); frames are 1 … ``frames``.

    ``blend_shape``: the forearm swells with the shape weight going 0 → 1; ``inbetween``: at weight
    0.5 it has already swollen 0.4 outwards and shifted 0.2 towards the hand (an in-between shape), so
    the swelling is not linear in the weight.
    """
    stage = new_stage(path)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(frames)
    root = UsdSkel.Root.Define(stage, "/Arm")
    stage.SetDefaultPrim(root.GetPrim())
    skeleton = UsdSkel.Skeleton.Define(stage, "/Arm/Skel")
    joints = ["shoulder", "shoulder/elbow"]
    skeleton.CreateJointsAttr(joints)
    shoulder = Gf.Matrix4d(1.0)
    elbow_local = Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(ELBOW_X, 0, 0))
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([shoulder, elbow_local]))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([shoulder, elbow_local]))
    anim = UsdSkel.Animation.Define(stage, "/Arm/Skel/Anim")
    anim.CreateJointsAttr(joints)
    anim.CreateTranslationsAttr(Vt.Vec3fArray([Gf.Vec3f(0), Gf.Vec3f(ELBOW_X, 0, 0)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1), Gf.Vec3h(1)]))
    rotations = anim.CreateRotationsAttr()
    for frame in range(1, frames + 1):
        degrees = 90.0 * (frame - 1) / max(frames - 1, 1)
        bend = Gf.Rotation(Gf.Vec3d(0, 0, 1), degrees).GetQuat()
        rotations.Set(Vt.QuatfArray([Gf.Quatf(1), Gf.Quatf(bend)]), frame)
    if blend_shape:
        anim.CreateBlendShapesAttr(["bulge"])
        weights = anim.CreateBlendShapeWeightsAttr()
        for frame in range(1, frames + 1):
            weights.Set(Vt.FloatArray([(frame - 1) / max(frames - 1, 1)]), frame)
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    geo = UsdGeom.Xform.Define(stage, "/Arm/Geo")
    geo.AddTranslateOp().Set(Gf.Vec3d(*GEO_OFFSET))
    points, faces = cylinder()
    mesh = UsdGeom.Mesh.Define(stage, "/Arm/Geo/Skin")
    authored = points - BIND_OFFSET
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(authored.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 4, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.ravel().astype(np.int32)))
    mesh.CreateExtentAttr(UsdGeom.PointBased.ComputeExtent(Vt.Vec3fArray.FromNumpy(authored.astype(np.float32))))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(*BIND_OFFSET)))
    if influences == "vertex":
        elbow = elbow_weights(points[:, 0])
        indices = np.tile(np.array([0, 1], dtype=np.int32), len(points))
        weights = np.stack([1.0 - elbow, elbow], axis=1).ravel().astype(np.float32)
        binding.CreateJointIndicesPrimvar(False, 2).Set(Vt.IntArray.FromNumpy(indices))
        binding.CreateJointWeightsPrimvar(False, 2).Set(Vt.FloatArray.FromNumpy(weights))
    else:  # rigid: the whole arm on the elbow
        binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([1]))
        binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
    if joints_on_mesh:  # the mesh's own joint order: index 0 is the elbow
        binding.CreateJointsAttr(["shoulder/elbow", "shoulder"])
        if influences == "vertex":
            binding.GetJointIndicesPrimvar().Set(Vt.IntArray.FromNumpy(1 - indices))
        else:
            binding.GetJointIndicesPrimvar().Set(Vt.IntArray([0]))
    if blend_shape:  # the forearm swells outwards by up to 0.3
        shape = UsdSkel.BlendShape.Define(stage, "/Arm/Geo/Skin/bulge")
        forearm = np.flatnonzero(points[:, 0] > ELBOW_X + 1)
        radial = points[forearm] * [0.0, 1.0, 1.0] / RADIUS
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy((0.3 * radial).astype(np.float32)))
        shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(forearm.astype(np.int32)))
        if inbetween:
            half = shape.CreateInbetween("half")
            half.SetWeight(0.5)
            half.SetOffsets(Vt.Vec3fArray.FromNumpy((0.4 * radial + [0.2, 0.0, 0.0]).astype(np.float32)))
        binding.CreateBlendShapesAttr(["bulge"])
        binding.CreateBlendShapeTargetsRel().SetTargets([shape.GetPath()])
    authoring.apply_hair_field(mesh.GetPrim(), count=count, seed=3, lift_angle=20.0)
    authoring.set_vertex_constraints(mesh.GetPrim(), {0: -1.0, len(points) - 1: 1.0})
    stage.GetRootLayer().Save()
    return path


def baked_stage(groomed: Path) -> Usd.Stage:
    """The groomed stage with USD's own skinning baked into an in-memory layer over it."""
    stage = Usd.Stage.Open(str(groomed))
    stage.SetEditTarget(Usd.EditTarget(_session_sublayer(stage)))
    assert UsdSkel.BakeSkinning(stage.Traverse(), Gf.Interval(stage.GetStartTimeCode(),
                                                              stage.GetEndTimeCode()))
    return stage


def _session_sublayer(stage: Usd.Stage) -> Sdf.Layer:
    layer = Sdf.Layer.CreateAnonymous("baked.usda")
    stage.GetSessionLayer().subLayerPaths.append(layer.identifier)
    return layer


def root_triangles(mesh, corners: np.ndarray) -> np.ndarray:
    """Index into ``mesh.triangles`` of every root's triangle, given as (h, 3) mesh point indices."""
    n = mesh.n_points

    def encode(triangles):
        a, b, c = np.sort(np.asarray(triangles, dtype=np.int64), axis=1).T
        return (a * n + b) * n + c

    keys = encode(mesh.triangles)
    order = np.argsort(keys)
    return order[np.searchsorted(keys[order], encode(corners))]
