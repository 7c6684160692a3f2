"""``add_region``: a face GeomSubset of family ``hairfield:regions`` with HairFieldRegionAPI and its density."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from pxr import Tf, Usd, UsdGeom, Vt

from ..errors import ConstraintError, InputError
from ..schema import rules, tokens
from .prims import topology, where


def add_region(mesh_prim: Usd.Prim, name: str, face_indices: Iterable[int],
               density_per_mm2: float) -> UsdGeom.Subset:
    """Define a region of the coat: a face GeomSubset with ``HairFieldRegionAPI`` and its density.

    The subset is the mesh's child ``name`` in family ``hairfield:regions``; the family is made
    ``nonOverlapping`` unless it already is a ``partition``. Defining a region again replaces it.

    Parameters
    ----------
    name : a valid prim name.
    face_indices : indices of the mesh's faces in the region (at least one).
    density_per_mm2 : hairs per mm² of skin (>= 0, ``schema.rules.REGION_DENSITY``).

    Raises
    ------
    InputError
        A bad name, a child of that name that is not a GeomSubset, or a bad density.
    ConstraintError
        Face indices out of range, or faces already in another region.
    """
    n_faces = topology(mesh_prim).n_faces
    at = where(mesh_prim)
    if not Tf.IsValidIdentifier(name):
        raise InputError(f"region name {name!r} is not a valid prim name", prim=at)
    density = rules.REGION_DENSITY.check(density_per_mm2, prim=at)
    faces = np.unique(np.asarray(list(face_indices), dtype=np.int64))
    if faces.size == 0 or faces[0] < 0 or faces[-1] >= n_faces:
        raise ConstraintError(f"region {name!r} needs face indices in 0..{n_faces - 1}", prim=at)
    existing = mesh_prim.GetChild(name)
    if existing and not existing.IsA(UsdGeom.Subset):
        raise InputError(f"cannot define region {name!r}: a {existing.GetTypeName() or 'typeless'} "
                         f"prim of that name exists", prim=at)
    mesh = UsdGeom.Mesh(mesh_prim)
    for other in UsdGeom.Subset.GetGeomSubsets(mesh, UsdGeom.Tokens.face, tokens.REGION_FAMILY):
        shared = np.intersect1d(faces, np.asarray(other.GetIndicesAttr().Get() or [], dtype=np.int64))
        if other.GetPrim().GetName() != name and shared.size:
            raise ConstraintError(f"region {name!r} shares {shared.size} face(s) with region "
                                  f"{other.GetPrim().GetName()!r} (first: {shared[0]})", prim=at)

    subset = UsdGeom.Subset.CreateGeomSubset(mesh, name, UsdGeom.Tokens.face, Vt.IntArray.FromNumpy(
        faces.astype(np.int32)), tokens.REGION_FAMILY)
    if UsdGeom.Subset.GetFamilyType(mesh, tokens.REGION_FAMILY) != UsdGeom.Tokens.partition:
        UsdGeom.Subset.SetFamilyType(mesh, tokens.REGION_FAMILY, UsdGeom.Tokens.nonOverlapping)
    prim = subset.GetPrim()
    prim.ApplyAPI(tokens.REGION_API)
    prim.GetAttribute(tokens.REGION_DENSITY).Set(density)
    return subset
