"""The field guides: arrows along the field at the points, and the constraint sites marked."""

import numpy as np
from pxr import Usd, UsdGeom

from meshes import grid_plane
from usd_hairfield.field.constraints import FieldConstraints
from usd_hairfield.io.guides import EDGE, SINK, SOURCE, VORTEX, define_guides, field_guides


def test_arrows_follow_the_field_and_markers_sit_on_their_sites():
    mesh = grid_plane(4, 4)  # 25 points in z = 0, fan-triangulated quads
    vectors = np.tile([2.0, 0.0, 0.3], (mesh.n_points, 1))  # off the skin on purpose: arrows project it
    normals = np.tile([0.0, 0.0, 1.0], (mesh.n_points, 1))
    constraints = FieldConstraints.none(mesh.n_points, len(mesh.triangles), mesh.n_edges)
    vertex = constraints.vertex.copy()
    vertex[[6, 18]] = [-1.0, 2.0]
    triangle = constraints.triangle.copy()
    triangle[3] = -1.0
    edge_value, edge_weight = constraints.edge_value.copy(), constraints.edge_weight.copy()
    edge_value[0], edge_weight[0] = -1.0, 10.0
    guides = field_guides(mesh, vectors, normals, FieldConstraints(vertex, triangle, edge_value, edge_weight))

    n = mesh.n_points
    assert list(guides.counts[:n]) == [5] * n
    arrows = guides.points[: 5 * n].reshape(n, 5, 3)
    assert np.allclose(arrows[:, 0], mesh.points)
    shaft = arrows[:, 1] - arrows[:, 0]
    assert np.allclose(shaft[:, 1:], 0.0) and np.all(shaft[:, 0] > 0)  # along +x, on the skin
    markers = guides.colors[n:]
    assert (np.all(markers == SOURCE, axis=1).sum(), np.all(markers == SINK, axis=1).sum()) == (3, 3)
    assert np.all(markers == EDGE, axis=1).sum() == 1 and np.all(markers == VORTEX, axis=1).sum() == 1
    star = guides.points[5 * n: 5 * n + 6]
    assert np.allclose(star[:, 2], 0.0) and np.allclose(star.mean(0), mesh.points[6])
    edge = guides.points[5 * n + 12: 5 * n + 14]
    tail, head = mesh.points[mesh.edges[0]]
    assert np.allclose(edge, [head, tail])  # a negative value: the field runs head → tail
    loop = guides.points[-4:]
    assert np.allclose(loop[0], loop[-1])
    turn = np.cross(loop[1] - loop[0], loop[2] - loop[1])[2]
    assert turn < 0  # a negative vortex turns clockwise about +z


def test_guides_are_written_as_guide_purpose_curves(tmp_path):
    mesh = grid_plane(2, 2)
    vectors = np.tile([1.0, 0.0, 0.0], (mesh.n_points, 1))
    normals = np.tile([0.0, 0.0, 1.0], (mesh.n_points, 1))
    guides = field_guides(mesh, vectors, normals)
    stage = Usd.Stage.CreateNew(str(tmp_path / "g.usda"))
    curves = define_guides(stage, "/field", guides)
    assert curves.GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    assert curves.GetTypeAttr().Get() == UsdGeom.Tokens.linear
    assert list(curves.GetCurveVertexCountsAttr().Get()) == list(guides.counts)
    points = np.asarray(curves.GetPointsAttr().Get(), dtype=np.float64)
    assert np.allclose(points, guides.points, atol=1e-6)  # float32 on disk
    color = curves.GetDisplayColorPrimvar()
    assert color.GetInterpolation() == UsdGeom.Tokens.uniform
    assert np.allclose(np.asarray(color.Get()), guides.colors, atol=1e-6)
    # The extent is the points' bounds grown by half the width on every side, as USD computes it:
    # the renderer culls the guides by it, so a stale or unpadded box would clip the arrows.
    half = guides.width / 2
    extent = np.asarray(curves.GetExtentAttr().Get(), dtype=np.float64)
    assert np.allclose(extent, [points.min(axis=0) - half, points.max(axis=0) + half], atol=1e-6)
    usd_extent = UsdGeom.BasisCurves.ComputeExtent(curves.GetPointsAttr().Get(), curves.GetWidthsAttr().Get())
    assert np.allclose(extent, np.asarray(usd_extent, dtype=np.float64), atol=1e-6)
