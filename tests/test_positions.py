"""Positions, not indices (SPEC §12): nearest_vertex, nearest_face and edge_path."""

import numpy as np
import pytest
from pxr import UsdGeom

from meshes import icosphere_arrays
from usd_hairfield import authoring
from usd_hairfield.errors import InputError
from usd_hairfield.mesh.closest import closest_on_triangles
from usd_scenes import define_mesh, new_stage


@pytest.fixture
def ball(tmp_path):
    points, faces = icosphere_arrays(3, 2.0)
    stage = new_stage(tmp_path / "ball.usda")
    prim = define_mesh(stage, "/Ball", points, np.full(len(faces), 3), faces.ravel())
    UsdGeom.Xformable(prim).AddTranslateOp().Set((10.0, 0.0, 0.0))   # positions stay mesh-local
    yield prim, points, faces
    del stage   # the stage lives as long as the test uses its prim


def test_nearest_vertex_of_one_point_and_of_many(ball):
    prim, points, _ = ball
    assert authoring.nearest_vertex(prim, points[17] * 1.05) == 17
    found = authoring.nearest_vertex(prim, points[[3, 40, 99]] * 1.2)
    assert found.tolist() == [3, 40, 99]


def test_nearest_face_is_the_face_under_a_point_above_it(ball):
    prim, points, faces = ball
    centres = points[faces[[5, 300, 1000]]].mean(axis=1)
    assert authoring.nearest_face(prim, centres * 1.1).tolist() == [5, 300, 1000]
    assert authoring.nearest_face(prim, centres[0] * 0.9) == 5     # from inside too


def test_closest_point_on_a_triangle_by_hand():
    a, b, c = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    queries = np.array([[0.2, 0.2, 1.0], [-1, -1, 0], [2, -1, 0], [0.5, -3, 0], [1, 1, 0], [0, 0.5, 0]])
    expected = np.array([[0.2, 0.2, 0], [0, 0, 0], [1, 0, 0], [0.5, 0, 0], [0.5, 0.5, 0], [0, 0.5, 0]])
    assert np.allclose(closest_on_triangles(queries, a, b, c), expected)


def test_edge_path_follows_a_polyline_as_connected_unique_edges(ball):
    prim, points, faces = ball
    # A quarter of the equator, drawn a little above the skin with a few points only.
    angles = np.linspace(0.0, np.pi / 2, 4)
    polyline = 2.1 * np.stack([np.cos(angles), np.sin(angles), np.zeros(4)], axis=1)
    path = authoring.edge_path(prim, polyline)
    assert path[0][0] == authoring.nearest_vertex(prim, polyline[0])
    assert path[-1][1] == authoring.nearest_vertex(prim, polyline[-1])
    assert all(b == a2 for (_, b), (a2, _) in zip(path[:-1], path[1:]))   # connected
    assert len({tuple(sorted(p)) for p in path}) == len(path)                 # no edge twice
    assert np.abs(points[np.array(path).ravel(), 2]).max() < 0.2             # near the equator
    authoring.set_edge_constraints(prim, [(pair, 1.0) for pair in path])     # and usable as is
    assert len(authoring.get_edge_constraints(prim)) == len(path)


def test_edge_path_cuts_loops(ball):
    prim, points, _ = ball
    there_and_back = np.array([points[0], points[0] + [0.0, 0.8, 0.0], points[0] + [0.0, 0.4, 0.0]]) * 1.01
    path = authoring.edge_path(prim, there_and_back)
    assert len({tuple(sorted(p)) for p in path}) == len(path)


@pytest.mark.parametrize("polyline, words", [([[0.0, 0.0, 2.0]], "at least two points"),
                                             ([[0.0, 0.0, 2.0], [0.0, 0.0, 2.001]], "stays near one"),
                                             ([[0.0, 0.0, np.nan], [1.0, 0.0, 0.0]], "must be finite")])
def test_edge_path_refuses_what_cannot_be_followed(ball, polyline, words):
    with pytest.raises(InputError, match=words) as refused:
        authoring.edge_path(ball[0], polyline)
    assert refused.value.prim == "/Ball"


def test_positions_need_a_mesh(tmp_path):
    stage = new_stage(tmp_path / "x.usda")
    xform = UsdGeom.Xform.Define(stage, "/X").GetPrim()
    assert xform
    with pytest.raises(InputError, match="Mesh prims only"):
        authoring.nearest_vertex(xform, (0.0, 0.0, 0.0))
