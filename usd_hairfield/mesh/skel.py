"""A mesh's UsdSkel binding as arrays: skeleton, joint influences per point, bind transform, blend shapes.

The mesh is groomed at its bind pose (its authored ``points``); :mod:`..io.skel_hair` binds the
hair to the same skeleton from what this module reads (SPEC §10). Everything is read through USD's
own ``UsdSkel.Cache`` skinning query, so inherited bindings (``skel:skeleton`` on an ancestor),
constant or vertex influences and the mesh's own ``skel:joints`` order resolve as UsdSkel resolves
them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel, Vt

from ..errors import ConstraintError, InputError
from .read import authors_influences

#: Influences whose weights sum this far from 1 are renormalised, with a warning.
WEIGHT_SUM_TOLERANCE = 1e-3


@dataclass(frozen=True, eq=False)
class SkinBinding:
    """How one mesh is skinned (picklable arrays).

    Attributes
    ----------
    skeleton : path of the bound Skeleton.
    joints : the mesh's own ``skel:joints`` order, or None when the influences index the skeleton's.
    indices, weights : (n, k) int32 / float32 joint indices and weights of every mesh point
        (constant influences repeated on every point), each row summing to 1.
    geom_bind : (4, 4) float64 ``primvars:skel:geomBindTransform`` (row vectors, USD's convention).
    blend_shapes : the mesh's ``skel:blendShapes`` names.
    blend_offsets : (s, n, 3) float32 offsets of every blend shape on every mesh point (scene units).
    inbetweens : per blend shape, its in-between shapes ``(name, weight, (n, 3) float32 offsets)``
        (UsdSkel's ``inbetweens:NAME``: the offsets at that shape weight, interpolated piecewise;
        weight None where it is not authored).
    warnings : what was repaired (weights renormalised).
    """

    skeleton: str
    joints: tuple[str, ...] | None
    indices: np.ndarray
    weights: np.ndarray
    geom_bind: np.ndarray
    blend_shapes: tuple[str, ...] = ()
    blend_offsets: np.ndarray | None = None
    inbetweens: tuple = ()
    warnings: tuple[str, ...] = ()

    @property
    def element_size(self) -> int:
        return int(self.indices.shape[1])


def skinning_query(prim: Usd.Prim):
    """``(UsdSkel.Cache, SkinningQuery, SkeletonQuery)`` of a skinned mesh, or None when it is not bound.

    Raises
    ------
    ConstraintError
        The mesh has joint influences but no skeleton bound (or no enclosing SkelRoot).
    """
    skeleton = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
    root = UsdSkel.Root.Find(prim)
    if not skeleton or not root:
        if authors_influences(prim):
            missing = "no skel:skeleton is bound to it" if not skeleton else "it is not under a SkelRoot"
            raise ConstraintError(f"the mesh has skel:jointIndices but {missing}; bind a Skeleton "
                                  f"(UsdSkelBindingAPI) or remove the influences", prim=str(prim.GetPath()))
        return None
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
    query = cache.GetSkinningQuery(prim)
    if not query or not query.HasJointInfluences():
        return None
    return cache, query, cache.GetSkelQuery(skeleton)


def read_skin_binding(prim: Usd.Prim) -> SkinBinding | None:
    """The mesh's binding, or None when it is not skinned.

    Raises
    ------
    ConstraintError
        Influences but no skeleton; influences naming joints the skeleton (or ``skel:joints``)
        does not have; negative or all-zero weights; blend shapes that do not match their targets.
    """
    found = skinning_query(prim)
    if found is None:
        return None
    _, query, skel_query = found
    where = str(prim.GetPath())
    n_points = len(UsdGeom.Mesh(prim).GetPointsAttr().Get() or [])
    size = int(query.GetNumInfluencesPerComponent())
    raw_indices = query.GetJointIndicesPrimvar().Get()
    raw_weights = query.GetJointWeightsPrimvar().Get()
    indices = np.asarray(raw_indices if raw_indices is not None else [], dtype=np.int32).reshape(-1, size)
    weights = np.asarray(raw_weights if raw_weights is not None else [], dtype=np.float64).reshape(-1, size)
    expected = 1 if query.IsRigidlyDeformed() else n_points
    if len(indices) != expected or weights.shape != indices.shape:
        raise ConstraintError(f"skel:jointIndices / jointWeights hold {len(indices)} / {len(weights)} "
                              f"elements of {size} but {query.GetInterpolation()} interpolation needs "
                              f"{expected}", prim=where)
    skeleton_joints = [str(j) for j in skel_query.GetJointOrder()]
    order = query.GetJointOrder()
    joints = tuple(str(j) for j in order) if order is not None else None
    _check_joints(indices, joints, skeleton_joints, str(skel_query.GetSkeleton().GetPath()), where)
    weights, warnings = _normalised(weights, where)
    indices, weights = (np.repeat(a, n_points, axis=0) if expected == 1 else a for a in (indices, weights))
    names, offsets, inbetweens = _blend_shapes(prim, query, n_points, where)
    return SkinBinding(str(skel_query.GetSkeleton().GetPath()), joints, indices, weights.astype(np.float32),
                       np.array(query.GetGeomBindTransform(), dtype=np.float64), names, offsets, inbetweens,
                       warnings)


def _check_joints(indices: np.ndarray, joints, skeleton_joints: list[str], skeleton: str, where: str) -> None:
    order = list(joints) if joints is not None else skeleton_joints
    if indices.size and (indices.min() < 0 or indices.max() >= len(order)):
        source = "skel:joints" if joints is not None else f"the skeleton {skeleton}"
        raise ConstraintError(f"skel:jointIndices name joint {int(indices.max())} (and min "
                              f"{int(indices.min())}) but {source} has {len(order)} joints", prim=where)
    unknown = sorted(set(order) - set(skeleton_joints))
    if unknown:
        raise ConstraintError(f"skel:joints names {len(unknown)} joints the skeleton {skeleton} does not "
                              f"have ({', '.join(unknown[:3])})", prim=where)


def _normalised(weights: np.ndarray, where: str) -> tuple[np.ndarray, tuple[str, ...]]:
    if not np.isfinite(weights).all() or (weights < 0).any():
        raise ConstraintError("skel:jointWeights has negative or non-finite weights", prim=where)
    sums = weights.sum(axis=1)
    if (sums <= 0).any():
        raise ConstraintError(f"skel:jointWeights of {int((sums <= 0).sum())} points are all zero "
                              f"(first: element {int(np.argmax(sums <= 0))})", prim=where)
    off = np.abs(sums - 1.0) > WEIGHT_SUM_TOLERANCE
    if not off.any():
        return weights, ()
    message = (f"{where}: skel:jointWeights of {int(off.sum())} of {len(sums)} elements do not sum to 1 "
               f"(from {sums.min():.3g} to {sums.max():.3g}); renormalised, for the mesh and its hair")
    return weights / sums[:, None], (message,)


def _blend_shapes(prim: Usd.Prim, query, n_points: int, where: str):
    names = tuple(str(n) for n in (query.GetBlendShapeOrder() or []))
    if not names:
        return (), None, ()
    targets = query.GetBlendShapeTargetsRel().GetTargets() if query.GetBlendShapeTargetsRel() else []
    if len(targets) != len(names):
        raise ConstraintError(f"skel:blendShapes names {len(names)} shapes but skel:blendShapeTargets "
                              f"has {len(targets)} targets", prim=where)
    offsets = np.zeros((len(names), n_points, 3), dtype=np.float32)
    inbetweens = []
    for slot, target in enumerate(targets):
        shape = UsdSkel.BlendShape(prim.GetStage().GetPrimAtPath(target))
        if not shape:
            raise ConstraintError(f"skel:blendShapeTargets {target} is not a BlendShape", prim=where)
        point_indices = shape.GetPointIndicesAttr().Get()
        points = np.arange(n_points) if point_indices is None else np.asarray(point_indices, dtype=np.int64)
        if points.size and (points.min() < 0 or points.max() >= n_points):
            raise ConstraintError(f"the blend shape {target} has point indices outside the mesh's "
                                  f"{n_points} points", prim=where)
        offsets[slot] = _dense_offsets(shape.GetOffsetsAttr().Get(), points, n_points, f"{target}", where)
        inbetweens.append(tuple(
            (between.GetAttr().GetBaseName(), float(between.GetWeight()) if between.HasAuthoredWeight() else None,
             _dense_offsets(between.GetOffsets(), points, n_points, f"{target} {between.GetAttr().GetName()}",
                            where))
            for between in sorted(shape.GetAuthoredInbetweens(), key=lambda b: b.GetAttr().GetName())))
    return names, offsets, tuple(inbetweens)


def _dense_offsets(values, points: np.ndarray, n_points: int, what: str, where: str) -> np.ndarray:
    """(n, 3) float32 offsets of every mesh point from a shape's sparse ``values`` at ``points``."""
    values = np.asarray(values if values is not None else [], dtype=np.float32).reshape(-1, 3)
    if len(values) != len(points):
        raise ConstraintError(f"the blend shape {what} has {len(values)} offsets for {len(points)} point "
                              f"indices on a mesh of {n_points} points", prim=where)
    dense = np.zeros((n_points, 3), dtype=np.float32)
    dense[points] = values
    return dense


def skinned_points(prim: Usd.Prim, found, time: float) -> np.ndarray:
    """(n, 3) float64 points of a skinned mesh at ``time`` in the mesh's local space, as UsdSkel poses it.

    Blend shapes apply first, then linear blend skinning (what ``UsdSkel.BakeSkinning`` computes);
    ``found`` is :func:`skinning_query`'s answer.
    """
    _, query, skel_query = found
    code = Usd.TimeCode(time)
    points = Vt.Vec3fArray(UsdGeom.Mesh(prim).GetPointsAttr().Get())  # deformed in place
    if query.HasBlendShapes() and skel_query.GetAnimQuery():
        _apply_blend_shapes(prim, query, skel_query.GetAnimQuery().ComputeBlendShapeWeights(code), points)
    if not query.ComputeSkinnedPoints(skel_query.ComputeSkinningTransforms(code), points, code):
        raise InputError(f"UsdSkel could not skin the mesh at time {time:g}", prim=str(prim.GetPath()))
    skel_to_world = UsdGeom.Xformable(skel_query.GetPrim()).ComputeLocalToWorldTransform(code)
    world_to_mesh = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(code).GetInverse()
    to_local = np.array(skel_to_world * world_to_mesh, dtype=np.float64)
    skinned = np.asarray(points, dtype=np.float64)
    # term by term rather than a matrix product: BLAS cuts the product by its thread count
    return (skinned[:, 0:1] * to_local[0, :3] + skinned[:, 1:2] * to_local[1, :3]
            + skinned[:, 2:3] * to_local[2, :3] + to_local[3, :3])


def _apply_blend_shapes(prim: Usd.Prim, query, weights, points: Vt.Vec3fArray) -> None:
    """Move ``points`` by the mesh's blend shapes at the animation's ``weights``, in-betweens
    included, with UsdSkel's own arithmetic (``UsdSkel.BlendShapeQuery``)."""
    mapper = query.GetBlendShapeMapper()
    shapes = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim))
    sub_weights, shape_indices, sub_indices = shapes.ComputeSubShapeWeights(
        mapper.Remap(weights) if mapper else weights)
    if not shapes.ComputeDeformedPoints(sub_weights, shape_indices, sub_indices,
                                        shapes.ComputeBlendShapePointIndices(),
                                        shapes.ComputeSubShapePointOffsets(), points):
        raise InputError("UsdSkel could not apply the blend shapes", prim=str(prim.GetPath()))


def joint_time_samples(found) -> tuple[float, ...]:
    """The time samples of the skeleton's animation (joint transforms and blend shape weights)."""
    _, _, skel_query = found
    anim = skel_query.GetAnimQuery()
    if not anim:
        return ()
    return tuple(sorted(set(anim.GetJointTransformTimeSamples()) | set(anim.GetBlendShapeWeightTimeSamples())))
