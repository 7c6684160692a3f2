"""The mesh prim being authored: checked to be a Mesh, its topology, HairFieldAPI applied, float primvars."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt

from ..errors import ConstraintError, InputError
from ..mesh.read import read_rest_pose
from ..mesh.topology import TriMesh, build_trimesh
from ..schema import rules, tokens


def where(prim: Usd.Prim) -> str | None:
    """The prim's path as errors name it."""
    return str(prim.GetPath()) if prim else None


def checked_mesh(prim: Usd.Prim) -> UsdGeom.Mesh:
    """The prim as a Mesh; an InputError naming it when it is none."""
    if not prim or not prim.IsA(UsdGeom.Mesh):
        what = f"a {prim.GetTypeName() or 'typeless'} prim" if prim else "an invalid prim"
        raise InputError(f"{tokens.HAIR_FIELD_API} and {tokens.HAIR_TYPE_API} apply to Mesh prims only; "
                         f"this is {what}", prim=where(prim))
    return UsdGeom.Mesh(prim)


def topology(prim: Usd.Prim) -> TriMesh:
    """The mesh's rest-pose topology, read and checked the way the pipeline reads it."""
    checked_mesh(prim)
    try:
        pose = read_rest_pose(prim)
        return build_trimesh(pose.points, pose.counts, pose.indices)
    except InputError as exc:
        raise exc.located(prim=where(prim))


def with_hair_field(prim: Usd.Prim) -> Usd.Prim:
    """The mesh prim with HairFieldAPI applied (applying it if needed)."""
    checked_mesh(prim)
    if not prim.HasAPI(tokens.HAIR_FIELD_API) and not prim.ApplyAPI(tokens.HAIR_FIELD_API):
        raise InputError(f"cannot apply {tokens.HAIR_FIELD_API} in the current edit target", prim=where(prim))
    return prim


def write_primvar(prim: Usd.Prim, name: str, values: np.ndarray, interpolation: str) -> None:
    """Author a float[] primvar (any indices it had are blocked: the values are given in full)."""
    primvar = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(tokens.primvar_base(name), Sdf.ValueTypeNames.FloatArray,
                                                      interpolation)
    primvar.SetInterpolation(interpolation)
    primvar.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(values, dtype=np.float32)))
    if primvar.IsIndexed():
        primvar.BlockIndices()


def check_values(name: str, values: np.ndarray, at: str | None) -> np.ndarray:
    """Refuse non-finite values, and negative ones where primvar ``name`` forbids them, with the
    words of its rule (``schema.rules.PRIMVARS``); returns the values."""
    problems = rules.PRIMVARS[name].value_problems(values)
    if problems:
        raise ConstraintError(problems[0], prim=at)
    return values
