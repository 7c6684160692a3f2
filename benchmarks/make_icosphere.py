"""Write an icosphere asset for the mesh benchmark:
``python benchmarks/make_icosphere.py LEVEL HAIRS OUT [--all-constraints] [--radius R]``.

Level ``L`` has ``20·4^L`` triangles (level 8: 1,310,720). The sphere has radius 5 (cm; metersPerUnit
0.01; ``--radius`` another), the mouse preset, ``HAIRS`` hairs, a source at the north pole and a sink at the south pole.
``--all-constraints`` adds every other kind: a vortex on the equator's face at +x and a line of
"along" edges (eastwards) around the equator, so the field stage takes its edge-constraint path.

At level 8 a mouse hair on the 5 cm sphere reaches over dozens of edges, so the coat takes the long-fur
growth over the skin; ``--radius 500`` keeps the hairs shorter than five edges (the straight growth),
so a whole process times the field stage rather than the growth (the field solve does not depend on
the scale).
"""

import sys
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, Vt

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from meshes import equator_edges, icosphere_arrays  # noqa: E402
from usd_hairfield.authoring import (  # noqa: E402
    apply_hair_field, set_edge_constraints, set_face_constraints, set_vertex_constraints)


def main(level: int, hairs: int, out_path: str, all_constraints: bool = False, radius: float = 5.0) -> None:
    points, faces = icosphere_arrays(level, radius=radius)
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
    if all_constraints:
        centre = points[faces].mean(axis=1)
        set_face_constraints(mesh.GetPrim(), {int(np.argmax(centre[:, 0] - np.abs(centre[:, 1]))): 1.0})
        set_edge_constraints(mesh.GetPrim(), _equator_edges(points, faces))
    stage.GetRootLayer().Save()


def _equator_edges(points: np.ndarray, faces: np.ndarray) -> list:
    """``((a, b), 1.0)`` for the equator's edges (y = 0), oriented eastwards about +y."""
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1),
                      axis=0)
    on, eastwards = equator_edges(points, edges, up=1)
    oriented = np.where(eastwards[:, None], edges, edges[:, ::-1])[on]
    return [((int(a), int(b)), 1.0) for a, b in oriented]


if __name__ == "__main__":
    options = sys.argv[4:]
    main(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], "--all-constraints" in options,
         float(options[options.index("--radius") + 1]) if "--radius" in options else 5.0)
