"""Write an icosphere asset for the mesh benchmark: ``python benchmarks/make_icosphere.py LEVEL HAIRS OUT``.

Level ``L`` has ``20·4^L`` triangles (level 8: 1,310,720). The sphere has radius 5 (cm; metersPerUnit
0.01), the mouse preset, ``HAIRS`` hairs, a source at the north pole and a sink at the south pole.
"""

import sys
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, Vt

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from meshes import icosphere_arrays  # noqa: E402
from usd_hairfield.schema.authoring import apply_hair_field, set_vertex_constraints  # noqa: E402


def main(level: int, hairs: int, out_path: str) -> None:
    points, faces = icosphere_arrays(level, radius=5.0)
    stage = Usd.Stage.CreateNew(out_path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    mesh = UsdGeom.Mesh.Define(stage, "/Sphere")
    stage.SetDefaultPrim(mesh.GetPrim())
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.astype(np.int32).ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    apply_hair_field(mesh.GetPrim(), preset="mouse", count=hairs)
    set_vertex_constraints(mesh.GetPrim(), {int(np.argmax(points[:, 1])): -1.0,
                                            int(np.argmin(points[:, 1])): 1.0})
    stage.GetRootLayer().Save()


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3])
