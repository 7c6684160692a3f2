"""Whitney interpolation: exact on gradients of linear functions, tangent unit directions, fallbacks."""

import numpy as np
import pytest

from meshes import grid_plane, icosphere
from usd_hairfield.errors import InputError
from usd_hairfield.field import FieldConstraints, dec, interpolate_field, solve_field
from usd_hairfield.field.interpolate import (average_vertex_vectors, corner_vectors, tangent_fallback,
                                             whitney_vectors)
from usd_hairfield.mesh import geometry
from usd_hairfield.mesh.topology import build_trimesh

GRADIENT = np.array([0.3, -1.7, 0.0])


def _tilted_jittered_plane():
    """A planar mesh with obtuse triangles, tilted out of z = 0 so no coordinate is special."""
    plane = grid_plane(6, 6)
    rng = np.random.default_rng(2)
    points = plane.points + np.c_[rng.uniform(-0.06, 0.06, (plane.n_points, 2)), np.zeros(plane.n_points)]
    rotation = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    return build_trimesh(points @ rotation.T, plane.face_vertex_counts, plane.face_vertex_indices), rotation


def test_whitney_reproduces_the_gradient_of_a_linear_function():
    mesh, rotation = _tilted_jittered_plane()
    gradient = rotation @ GRADIENT                       # in the plane of the mesh
    one_form = dec.d0(mesh) @ (mesh.points @ gradient)
    np.testing.assert_allclose(corner_vectors(mesh, one_form), np.broadcast_to(gradient, (len(mesh.triangles), 3, 3)),
                               atol=1e-12)
    np.testing.assert_allclose(average_vertex_vectors(mesh, corner_vectors(mesh, one_form)),
                               np.broadcast_to(gradient, (mesh.n_points, 3)), atol=1e-12)
    rng = np.random.default_rng(0)
    triangle = rng.integers(0, len(mesh.triangles), 500)
    inside = whitney_vectors(mesh, one_form, triangle, rng.dirichlet((1.0, 1.0, 1.0), 500))
    np.testing.assert_allclose(inside, np.broadcast_to(gradient, (500, 3)), atol=1e-12)


def test_whitney_of_a_rotation_field_in_one_triangle():
    # The 1-form with value 1 on every edge, counter-clockwise: Whitney gives u = (ω/2) N × (x − centroid)
    # with circulation 3 = ω A, i.e. ω = 3 / A.
    mesh = build_trimesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2])
    one_form = np.array([1.0, -1.0, 1.0])               # edges (0,1), (0,2), (1,2); 2 → 0 is against (0,2)
    np.testing.assert_allclose(dec.d1(mesh) @ one_form, [3.0])
    centre = np.array([[1 / 3, 1 / 3, 1 / 3]])
    np.testing.assert_allclose(whitney_vectors(mesh, one_form, np.array([0]), centre), [[0, 0, 0]], atol=1e-15)
    corner = whitney_vectors(mesh, one_form, np.array([0]), np.array([[1.0, 0.0, 0.0]]))
    omega = 3.0 / 0.5
    expected = 0.5 * omega * np.cross([0, 0, 1], np.array([0, 0, 0]) - np.array([1 / 3, 1 / 3, 0]))
    np.testing.assert_allclose(corner, [expected], atol=1e-14)


def test_directions_are_unit_tangent_and_follow_the_smooth_normal():
    mesh = icosphere(2)
    vertex = np.zeros(mesh.n_points)
    vertex[0], vertex[3] = -1.0, 1.0
    field = solve_field(mesh, FieldConstraints(vertex, np.zeros(len(mesh.triangles)), np.zeros(mesh.n_edges),
                                               np.zeros(mesh.n_edges)))
    rng = np.random.default_rng(1)
    triangle = rng.integers(0, len(mesh.triangles), 3000)
    barycentric = rng.dirichlet((1.0, 1.0, 1.0), 3000)
    normals = field.normals(mesh, triangle, barycentric)
    directions = field.directions(mesh, triangle, barycentric)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-12)
    assert np.abs(np.einsum("hi,hi->h", directions, normals)).max() < 1e-12
    # on a sphere the smooth normal at a point is close to the radial direction (≈ 1° at level 2)
    position = np.einsum("hk,hki->hi", barycentric, mesh.points[mesh.triangles[triangle]])
    radial = position / np.linalg.norm(position, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.einsum("hi,hi->h", normals, radial).min())) < 3.0
    corners = field.normals(mesh, np.arange(len(mesh.triangles)), np.tile([1.0, 0.0, 0.0], (len(mesh.triangles), 1)))
    np.testing.assert_allclose(corners, geometry.vertex_normals(mesh)[mesh.triangles[:, 0]], atol=1e-15)
    # Normals handed in are used as they are: the same bytes as computing them inside.
    assert field.directions(mesh, triangle, barycentric, normals=normals).tobytes() == directions.tobytes()


def test_a_vanishing_blend_uses_the_whitney_vector_at_the_point():
    mesh = icosphere(2)
    source, sink = 0, 3                                  # antipodal icosahedron corners: symmetric
    np.testing.assert_allclose(mesh.points[source], -mesh.points[sink])
    vertex = np.zeros(mesh.n_points)
    vertex[source], vertex[sink] = -1.0, 1.0
    field = solve_field(mesh, FieldConstraints(vertex, np.zeros(len(mesh.triangles)), np.zeros(mesh.n_edges),
                                               np.zeros(mesh.n_edges)))
    around = np.flatnonzero((mesh.triangles == source).any(axis=1))
    # the corner vectors around the source cancel in the tangent plane (they only add up along the normal)
    at_source, normal = field.vertex_vectors[source], field.vertex_normals[source]
    assert np.linalg.norm(at_source - (at_source @ normal) * normal) < 1e-12
    corner = np.argmax(mesh.triangles[around] == source, axis=1)
    barycentric = np.eye(3)[corner]
    directions = field.directions(mesh, around, barycentric)
    # each triangle's Whitney vector at the source corner points into that triangle, away from the source
    into = mesh.points[mesh.triangles[around]].mean(axis=1) - mesh.points[source]
    into /= np.linalg.norm(into, axis=1, keepdims=True)
    assert np.einsum("hi,hi->h", directions, into).min() > 0.8


def test_fallback_is_unit_tangent_and_switches_axis_near_the_normal():
    normals = geometry.normalize_rows(np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 1e-3],
                                                [1.0, 1.0, 0.0]]))
    result = tangent_fallback(normals, np.array([0.0, -1.0, 0.0]))
    np.testing.assert_allclose(result[0], [0.0, -1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(result[1], [1.0, 0.0, 0.0], atol=1e-15)      # "down" is the normal: x instead
    np.testing.assert_allclose(result[2], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(result[3], np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0), atol=1e-15)


def test_bad_inputs_are_clear_errors():
    mesh = icosphere(1)
    with pytest.raises(InputError, match="fallback"):
        interpolate_field(mesh, np.zeros(mesh.n_edges), (), fallback=(0.0, 0.0, 0.0))
    field = interpolate_field(mesh, np.zeros(mesh.n_edges), (0,))
    with pytest.raises(InputError, match="barycentric"):
        field.directions(mesh, np.array([0, 1]), np.array([[1.0, 0.0, 0.0]]))
    with pytest.raises(InputError, match="normals of shape"):
        field.directions(mesh, np.array([0]), np.array([[1.0, 0.0, 0.0]]), normals=np.zeros((2, 3)))
