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
            write_curves(stage, f"/Mouse/Body_hair/curves_{k:04d}", stop - start, share, seed=4 * k)
    stage.GetRootLayer().Export(out_path)


def write_curves(stage, path: str, hairs: int, points: int, seed: int = 0) -> None:
    """One prim's arrays, as the hair layer holds them: distinct float arrays (a crate file stores
    an array once however often it appears, so copies would be free), the hair type and colour as
    four values and per-hair indices, and roots' faces and triangles that rise the way planned
    roots do."""
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    counts = np.full(hairs, points // hairs, dtype=np.int32)
    counts[: points - counts.sum()] += 1
    curves.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
    base = float(seed)
    xyz = np.linspace(base, base + 1.0, 3 * points, dtype=np.float32).reshape(points, 3)
    curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(xyz))
    curves.CreateWidthsAttr(Vt.FloatArray.FromNumpy(xyz[:, 0] + np.float32(0.5)))
    curves.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(xyz[[0, -1]]))
    primvars = UsdGeom.PrimvarsAPI(curves)

    def per_hair(k: int) -> np.ndarray:
        return np.linspace(base + k, base + k + 1.0, 3 * hairs, dtype=np.float32).reshape(hairs, 3)

    ids = np.arange(hairs, dtype=np.int32)
    type_id = (ids % 4).astype(np.int32)
    face = ids // 133                                           # about the mouse's hairs a face
    uniform = UsdGeom.Tokens.uniform
    for name, kind, values in (("hairType", Sdf.ValueTypeNames.TokenArray,
                                Vt.TokenArray(["guard", "awl", "auchene", "zigzag"])),
                               ("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                Vt.Vec3fArray.FromNumpy(np.eye(4, 3, dtype=np.float32)))):
        primvar = primvars.CreatePrimvar(name, kind, uniform)
        primvar.Set(values)
        primvar.SetIndices(Vt.IntArray.FromNumpy(type_id))
    for name, kind, value in (("hairTypeId", Sdf.ValueTypeNames.IntArray, Vt.IntArray.FromNumpy(type_id)),
                              ("hairfield:rootFace", Sdf.ValueTypeNames.IntArray, Vt.IntArray.FromNumpy(face)),
                              ("hairfield:rootTriangle", Sdf.ValueTypeNames.Int3Array,
                               Vt.Vec3iArray.FromNumpy(face[:, None] + np.arange(3, dtype=np.int32))),
                              ("hairfield:rootBarycentric", Sdf.ValueTypeNames.Float3Array,
                               Vt.Vec3fArray.FromNumpy(per_hair(1))),
                              ("hairfield:rootDirection", Sdf.ValueTypeNames.Vector3fArray,
                               Vt.Vec3fArray.FromNumpy(per_hair(2))),
                              ("st", Sdf.ValueTypeNames.TexCoord2fArray,
                               Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(per_hair(3)[:, :2])))):
        primvars.CreatePrimvar(name, kind, uniform).Set(value)


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], *map(int, sys.argv[4:5]))
