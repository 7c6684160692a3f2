"""Authored constraint encodings → constraints on the triangle mesh, checked by hand."""

import numpy as np
import pytest

from usd_hairfield.errors import TopologyError
from usd_hairfield.field.constraints import edge_constraints, triangle_constraints
from usd_hairfield.mesh.topology import build_trimesh

# Two quads side by side: 0-1-4-3 and 1-2-5-4 (counter-clockwise seen from +z).
POINTS = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [0, 1, 0], [1, 1, 0], [3, 1, 0]], float)
COUNTS = [4, 4]
INDICES = [0, 1, 4, 3, 1, 2, 5, 4]


def edge_index(mesh, a, b):
    return int(np.flatnonzero((mesh.edges[:, 0] == min(a, b)) & (mesh.edges[:, 1] == max(a, b)))[0])


def test_fan_triangulation_keeps_face_map_and_face_vertex_map():
    mesh = build_trimesh(POINTS, COUNTS, INDICES)
    assert mesh.triangles.tolist() == [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]]
    assert mesh.tri_face.tolist() == [0, 0, 1, 1]
    assert mesh.tri_corner.tolist() == [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]
    assert mesh.n_edges == 9  # 7 polygon edges + 2 fan diagonals
    assert mesh.n_components == 1


def test_left_handed_meshes_are_rewound_so_normals_face_the_front():
    mesh = build_trimesh(POINTS, COUNTS, INDICES, left_handed=True)
    p = mesh.points[mesh.triangles]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(normals[:, 2] < 0)  # CCW seen from +z is the back side of a leftHanded mesh
    assert np.array_equal(mesh.face_vertex_indices[mesh.tri_corner], mesh.triangles)


def test_face_value_is_split_over_its_triangles_by_area():
    mesh = build_trimesh(POINTS, COUNTS, INDICES)
    split = triangle_constraints(mesh, np.array([0.0, 3.0]))
    # Face 1 is a 2 × 1 rectangle fanned from point 1 into two triangles of area 1 each.
    assert split == pytest.approx([0.0, 0.0, 1.5, 1.5])


def test_half_edge_values_become_signed_edge_values():
    mesh = build_trimesh(POINTS, COUNTS, INDICES)
    values = np.zeros(8)
    weights = np.full(8, 10.0)
    values[0] = 2.0    # face 0, corner 0: edge 0 → 1, along its orientation
    values[2] = 1.0    # face 0, corner 2: edge 4 → 3, against the edge (3, 4)
    value, weight = edge_constraints(mesh, values, weights)
    assert value[edge_index(mesh, 0, 1)] == pytest.approx(2.0)
    assert value[edge_index(mesh, 3, 4)] == pytest.approx(-1.0)
    assert weight[edge_index(mesh, 0, 1)] == pytest.approx(10.0)
    assert np.count_nonzero(value) == 2
    assert np.count_nonzero(weight) == 2


def test_both_half_edges_combine_into_one_constraint():
    mesh = build_trimesh(POINTS, COUNTS, INDICES)
    values = np.zeros(8)
    values[1] = 1.0    # face 0, corner 1: 1 → 4 along
    values[7] = -1.0   # face 1, corner 3: 4 → 1 against, i.e. also 1 → 4
    value, _ = edge_constraints(mesh, values, np.ones(8))
    assert value[edge_index(mesh, 1, 4)] == pytest.approx(1.0)
    values[7] = 1.0    # now the two half-edges contradict each other
    value, weight = edge_constraints(mesh, values, np.ones(8))
    assert value[edge_index(mesh, 1, 4)] == 0.0 and weight[edge_index(mesh, 1, 4)] == 0.0


def test_non_manifold_edges_are_refused_with_the_points_named():
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    with pytest.raises(TopologyError, match="non-manifold edge between points 0 and 1"):
        build_trimesh(points, [3, 3, 3], [0, 1, 2, 1, 0, 3, 0, 1, 4])


def test_duplicate_and_repeated_point_faces_are_dropped():
    mesh = build_trimesh(POINTS, [4, 4, 4, 3], INDICES + [0, 1, 4, 3, 0, 0, 1])
    assert len(mesh.triangles) == 4
    assert mesh.dropped_triangles == 3
