"""Bind hair curves to their mesh's skeleton (SPEC §10): UsdSkel then deforms the hair with the rig.

Every point of a hair carries its root's influences: the joint influences of the root triangle's
three corners, blended by the root's barycentric weights, the strongest ``elementSize`` kept (the
mesh's own element size) and renormalised. The hair gets the mesh's ``geomBindTransform`` (its points
are in the mesh's local space, like the mesh's), its ``skel:joints`` and, for blend shapes,
``BlendShape`` prims under the curves whose offsets (and in-betweens' offsets) move every point of
a hair by its root's blended offset. Nothing per frame is written.
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Tf, UsdGeom, UsdSkel, Vt

from ..mesh.skel import SkinBinding
from ..mesh.topology import TriMesh
from ..ragged import ragged_arange


def root_influences(binding: SkinBinding, corners: np.ndarray, barycentric: np.ndarray):
    """Joint influences of every hair root.

    Parameters
    ----------
    binding : the mesh's skin binding (``k`` influences per point).
    corners : (h, 3) int mesh point indices of every root's triangle.
    barycentric : (h, 3) float weights of those corners.

    Returns
    -------
    indices, weights : (h, k) int32 / float32; each row sums to 1, strongest influence first,
        unused slots index 0 with weight 0 (UsdSkel's padding).
    """
    h, k = len(corners), binding.element_size
    joint = binding.indices[corners].reshape(h, -1).astype(np.int64)
    weight = (binding.weights[corners] * np.asarray(barycentric, dtype=np.float64)[:, :, None]).reshape(h, -1)
    n_joints = int(joint.max(initial=0)) + 1
    keys, inverse = np.unique((np.arange(h)[:, None] * n_joints + joint).ravel(), return_inverse=True)
    summed = np.bincount(inverse.ravel(), weights=weight.ravel(), minlength=len(keys))
    row, joint = keys // n_joints, keys % n_joints
    order = np.lexsort((joint, -summed, row))  # per root: strongest first, ties by joint index
    _, rank = ragged_arange(np.bincount(row, minlength=h))
    keep = order[rank < k]
    slot = rank[rank < k]
    indices = np.zeros((h, k), dtype=np.int32)
    weights = np.zeros((h, k), dtype=np.float64)
    indices[row[keep], slot] = joint[keep]
    weights[row[keep], slot] = summed[keep]
    weights /= weights.sum(axis=1, keepdims=True)
    return indices, weights.astype(np.float32)


def bind_curves(curves: UsdGeom.BasisCurves, coat, mesh: TriMesh, binding: SkinBinding) -> None:
    """Bind one curves prim holding ``coat`` (grown on ``mesh``) to the mesh's skeleton."""
    corners = mesh.triangles[coat.root_triangle]
    counts = coat.curve_vertex_counts
    indices, weights = root_influences(binding, corners, coat.root_barycentric)
    skel = UsdSkel.BindingAPI.Apply(curves.GetPrim())
    skel.CreateSkeletonRel().SetTargets([Sdf.Path(binding.skeleton)])
    k = binding.element_size
    skel.CreateJointIndicesPrimvar(False, k).Set(Vt.IntArray.FromNumpy(np.repeat(indices, counts, axis=0).ravel()))
    skel.CreateJointWeightsPrimvar(False, k).Set(Vt.FloatArray.FromNumpy(np.repeat(weights, counts, axis=0).ravel()))
    skel.CreateGeomBindTransformAttr(Gf.Matrix4d(binding.geom_bind.tolist()))
    if binding.joints is not None:
        skel.CreateJointsAttr(Vt.TokenArray(list(binding.joints)))
    if binding.blend_shapes:
        _blend_shapes(curves, corners, coat.root_barycentric, counts, binding, skel)


def _blend_shapes(curves, corners, barycentric, counts, binding: SkinBinding, skel) -> None:
    """One BlendShape under the curves per mesh shape, with the mesh shape's in-betweens: every
    point of a hair moves by its root's blended offset of each."""
    stage = curves.GetPrim().GetStage()
    starts = np.cumsum(counts) - counts
    targets = []
    for name, offsets, inbetweens in zip(binding.blend_shapes, binding.blend_offsets, binding.inbetweens):
        roots = [_root_offsets(barycentric, corners, offsets)]
        roots += [_root_offsets(barycentric, corners, between) for _, _, between in inbetweens]
        moved = np.flatnonzero(np.any(np.stack(roots) != 0, axis=(0, 2)))  # sparse: only hairs it moves
        hair, offset = ragged_arange(counts[moved])
        shape = UsdSkel.BlendShape.Define(stage, curves.GetPath().AppendChild(Tf.MakeValidIdentifier(name)))
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(roots[0][moved][hair])))
        shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy((starts[moved][hair] + offset).astype(np.int32)))
        for (between_name, weight, _), root in zip(inbetweens, roots[1:]):
            between = shape.CreateInbetween(between_name)
            if weight is not None:
                between.SetWeight(weight)
            between.SetOffsets(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(root[moved][hair])))
        targets.append(shape.GetPath())
    skel.CreateBlendShapesAttr(Vt.TokenArray(list(binding.blend_shapes)))
    skel.CreateBlendShapeTargetsRel().SetTargets(targets)


def _root_offsets(barycentric: np.ndarray, corners: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(h, 3) float32 offset of every root: its triangle's corner ``offsets`` (n, 3) blended."""
    w = np.asarray(barycentric, dtype=np.float32)
    return w[:, 0:1] * offsets[corners[:, 0]] + w[:, 1:2] * offsets[corners[:, 1]] + w[:, 2:3] * offsets[corners[:, 2]]
