"""The floor: a Python process that imports usd-core and writes a coat's arrays to a ``.usdc``.

Run as a whole process: ``python benchmarks/floor.py HAIRS POINTS OUT.usdc [CHUNK]``. It writes
BasisCurves with the same arrays (types and sizes) as a ``usdhair process`` hair layer of ``HAIRS``
curves and ``POINTS`` points, filled with cheap values: no hair is grown, only USD is paid for.
With ``CHUNK`` the curves are cut into prims of that many, as the hair layer cuts large coats
(``io.hair_prim.CHUNK_HAIRS``); without it they are one prim.
"""

import sys

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt


def main(hairs: int, points: int, out_path: str, chunk: int = 0) -> None:
    stage = Usd.Stage.CreateInMemory()
    if not chunk:
        write_curves(stage, "/Mouse/Body_hair/curves", hairs, points)
    else:
        cuts = list(range(0, hairs, chunk)) + [hairs]
        for k, (start, stop) in enumerate(zip(cuts[:-1], cuts[1:])):
            share = points * stop // hairs - points * start // hairs
            write_curves(stage, f"/Mouse/Body_hair/curves_{k:04d}", stop - start, share)
    stage.GetRootLayer().Export(out_path)


def write_curves(stage, path: str, hairs: int, points: int) -> None:
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    counts = np.full(hairs, points // hairs, dtype=np.int32)
    counts[: points - counts.sum()] += 1
    curves.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
    xyz = np.linspace(0.0, 1.0, 3 * points, dtype=np.float32).reshape(points, 3)
    curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(xyz))
    curves.CreateWidthsAttr(Vt.FloatArray.FromNumpy(xyz[:, 0].copy()))
    curves.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(xyz[[0, -1]]))
    primvars = UsdGeom.PrimvarsAPI(curves)
    per_hair = xyz[:hairs]
    ids = np.arange(hairs, dtype=np.int32)
    uniform = UsdGeom.Tokens.uniform
    primvars.CreatePrimvar("hairfield:hairType", Sdf.ValueTypeNames.TokenArray, uniform).Set(
        Vt.TokenArray(["guard"] * hairs))
    for name, kind, value in (("hairfield:hairTypeId", Sdf.ValueTypeNames.IntArray, Vt.IntArray.FromNumpy(ids)),
                              ("hairfield:rootFace", Sdf.ValueTypeNames.IntArray, Vt.IntArray.FromNumpy(ids)),
                              ("hairfield:rootTriangle", Sdf.ValueTypeNames.Int3Array,
                               Vt.Vec3iArray.FromNumpy(np.repeat(ids[:, None], 3, axis=1))),
                              ("hairfield:rootBarycentric", Sdf.ValueTypeNames.Float3Array,
                               Vt.Vec3fArray.FromNumpy(per_hair)),
                              ("hairfield:rootDirection", Sdf.ValueTypeNames.Vector3fArray,
                               Vt.Vec3fArray.FromNumpy(per_hair)),
                              ("displayColor", Sdf.ValueTypeNames.Color3fArray, Vt.Vec3fArray.FromNumpy(per_hair)),
                              ("st", Sdf.ValueTypeNames.TexCoord2fArray,
                               Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(per_hair[:, :2])))):
        primvars.CreatePrimvar(name, kind, uniform).Set(value)


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], *map(int, sys.argv[4:5]))
