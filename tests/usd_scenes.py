"""Real USD files on disk for the pipeline's tests (built with the package's authoring API)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom

import usd_hairfield  # noqa: F401  (registers the schemas)
from usd_hairfield import authoring


def define_mesh(stage: Usd.Stage, path: str, points, counts, indices) -> Usd.Prim:
    """A Mesh prim with the given topology and a correct extent."""
    mesh = UsdGeom.Mesh.Define(stage, path)
    points = np.asarray(points, dtype=np.float32)
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr(np.asarray(counts, dtype=np.int32))
    mesh.CreateFaceVertexIndicesAttr(np.asarray(indices, dtype=np.int32))
    mesh.CreateExtentAttr([Gf.Vec3f(*map(float, points.min(0))), Gf.Vec3f(*map(float, points.max(0)))])
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    return mesh.GetPrim()


def new_stage(path: Path, *, up_axis: str = "Y", meters_per_unit: float = 0.01) -> Usd.Stage:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    return stage


def sphere_asset(path: Path, *, level: int = 3, radius: float = 1.0, count: int = 3000,
                 source_sink: bool = True, seed: int = 1) -> Path:
    """An icosphere ``/World/Ball`` with a source at a vertex and a sink at its antipode.

    The source's direction is authored as ``customData`` ``poleAxis`` on the mesh for the tests.
    """
    from meshes import icosphere_arrays

    points, faces = icosphere_arrays(level, radius)
    stage = new_stage(path)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    prim = define_mesh(stage, "/World/Ball", points, np.full(len(faces), 3), faces.ravel())
    authoring.apply_hair_field(prim, count=count, seed=seed, lift_angle=20.0)
    if source_sink:
        north = int(np.argmax(points[:, 2]))
        south = int(np.argmin(points @ points[north]))
        authoring.set_vertex_constraints(prim, {north: -1.0, south: 1.0})
        prim.SetCustomDataByKey("poleAxis", Gf.Vec3d(*map(float, points[north] / radius)))
    stage.GetRootLayer().Save()
    return path


def read_curves(path: Path, prim_path: str, time=Usd.TimeCode.Default()) -> dict:
    """The arrays of a written BasisCurves prim, flattened, as numpy."""
    stage = Usd.Stage.Open(str(path))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath(prim_path))
    assert curves, f"no BasisCurves at {prim_path}"
    primvars = UsdGeom.PrimvarsAPI(curves)
    out = {"points": np.asarray(curves.GetPointsAttr().Get(time)),
           "counts": np.asarray(curves.GetCurveVertexCountsAttr().Get()),
           "widths": np.asarray(curves.GetWidthsAttr().Get()),
           "stage": stage, "curves": curves}
    for name in ("hairType", "hairTypeId", "hairfield:rootFace", "hairfield:rootTriangle",
                 "hairfield:rootBarycentric", "hairfield:rootDirection", "st", "displayColor"):
        primvar = primvars.GetPrimvar(name)
        if primvar and primvar.HasAuthoredValue():
            out[name] = np.asarray(primvar.ComputeFlattened(), dtype=object if name == "hairType" else None)
            out[name + ":interpolation"] = primvar.GetInterpolation()
    out["starts"] = np.cumsum(out["counts"]) - out["counts"]
    return out
