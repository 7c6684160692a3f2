"""Equation 1: known fields on small meshes, the units convention, topology edge cases, fast paths."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshes import equator_edges, grid_plane, icosphere, merged, torus, uv_sphere
from usd_hairfield.errors import ConstraintError
from usd_hairfield.field import FieldConstraints, dec, solve_field, solve_one_form
from usd_hairfield.field import edge_cg, equation1, harmonic, solve
from usd_hairfield.field.interpolate import tangent_fallback
from usd_hairfield.mesh import geometry
from usd_hairfield.mesh.topology import build_trimesh


def constraints_for(mesh, *, vertex=None, triangle=None, edge_value=None, edge_weight=None):
    none = FieldConstraints.none(mesh.n_points, len(mesh.triangles), mesh.n_edges)
    pick = lambda given, default: default if given is None else np.asarray(given, dtype=np.float64)
    return FieldConstraints(pick(vertex, none.vertex), pick(triangle, none.triangle),
                            pick(edge_value, none.edge_value), pick(edge_weight, none.edge_weight))


def poles(mesh, source=-1.0, sink=1.0):
    """Source at the +z pole, sink at the −z pole."""
    vertex = np.zeros(mesh.n_points)
    vertex[np.argmax(mesh.points[:, 2])] = source
    vertex[np.argmin(mesh.points[:, 2])] = sink
    return vertex


def pole_vortices(mesh, strength=1.0):
    """+strength spread by area over the triangles at the +z pole, −strength at the −z pole."""
    areas = geometry.triangle_areas(mesh)
    triangle = np.zeros(len(mesh.triangles))
    for pole, sign in ((np.argmax(mesh.points[:, 2]), 1.0), (np.argmin(mesh.points[:, 2]), -1.0)):
        ring = (mesh.triangles == pole).any(axis=1)
        triangle[ring] = sign * strength * areas[ring] / areas[ring].sum()
    return triangle


def random_points(mesh, count=4000, seed=0):
    rng = np.random.default_rng(seed)
    triangle = rng.integers(0, len(mesh.triangles), count)
    barycentric = rng.dirichlet((1.0, 1.0, 1.0), count)
    position = np.einsum("hk,hki->hi", barycentric, mesh.points[mesh.triangles[triangle]])
    return triangle, barycentric, position


def angles(a, b):
    """Degrees between rows of a and b (b need not be unit)."""
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.einsum("hi,hi->h", a, b), -1.0, 1.0)))


def tangent(vectors, position):
    unit = position / np.linalg.norm(position, axis=1, keepdims=True)
    return vectors - np.einsum("hi,hi->h", vectors, unit)[:, None] * unit


def assert_usable(directions, normals):
    assert np.isfinite(directions).all()
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-12)
    assert np.abs(np.einsum("hi,hi->h", directions, normals)).max() < 1e-9


@pytest.mark.parametrize("mesh", [icosphere(3), uv_sphere(24, 12)], ids=["icosphere", "uv-sphere-quads"])
def test_source_and_sink_flow_along_meridians(mesh):
    field = solve_field(mesh, constraints_for(mesh, vertex=poles(mesh)))
    triangle, barycentric, position = random_points(mesh)
    directions = field.directions(mesh, triangle, barycentric)
    south = tangent(np.tile([0.0, 0.0, -1.0], (len(position), 1)), position)
    assert np.median(angles(directions, south)) < 2.0
    assert_usable(directions, field.normals(mesh, triangle, barycentric))


def test_opposite_pole_vortices_give_zonal_flow_counter_clockwise_about_z():
    mesh = icosphere(3)
    field = solve_field(mesh, constraints_for(mesh, triangle=pole_vortices(mesh)))
    triangle, barycentric, position = random_points(mesh)
    east = np.cross([0.0, 0.0, 1.0], position)          # counter-clockwise seen from +z
    keep = np.linalg.norm(east, axis=1) > 0.2
    error = angles(field.directions(mesh, triangle, barycentric)[keep], east[keep])
    assert np.median(error) < 2.0


def test_vertex_and_triangle_values_are_integrated_divergence_and_circulation():
    mesh = icosphere(2)
    vertex, triangle = poles(mesh, -2.0, 2.0), pole_vortices(mesh, 1.5)
    one_form, _ = solve_one_form(mesh, constraints_for(mesh, vertex=vertex, triangle=triangle))
    divergence = dec.d0(mesh).T @ (dec.star1(mesh) * one_form)
    np.testing.assert_allclose(divergence, vertex, atol=1e-7)
    np.testing.assert_allclose(dec.d1(mesh) @ one_form, triangle, atol=1e-7)


def _row_edges(mesh, y):
    """The edges of the plane lying on the line at height y (oriented +x: tail < head)."""
    p = mesh.points[mesh.edges]
    return (np.abs(p[:, 0, 1] - y) < 1e-9) & (np.abs(p[:, 1, 1] - y) < 1e-9)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_edge_constraints_along_a_line_are_followed_or_opposed(sign):
    mesh = grid_plane(16, 16)
    line = _row_edges(mesh, 0.5)
    field = solve_field(mesh, constraints_for(mesh, edge_value=sign * line, edge_weight=10.0 * line))
    triangle, barycentric, position = random_points(mesh)
    near = np.abs(position[:, 1] - 0.5) < 0.1
    along = np.tile([sign, 0.0, 0.0], (int(near.sum()), 1))
    assert np.median(angles(field.directions(mesh, triangle[near], barycentric[near]), along)) < 3.0


def test_default_edge_weight_pulls_visibly_but_a_source_still_shows():
    mesh = uv_sphere(32, 16)
    z = mesh.points[mesh.edges][:, :, 2]
    equator = (np.abs(z) < 1e-9).all(axis=1)
    p = mesh.points[mesh.edges]
    east = np.einsum("ei,ei->e", np.cross([0.0, 0.0, 1.0], p[:, 0]), p[:, 1] - p[:, 0])
    constraints = constraints_for(mesh, vertex=poles(mesh), edge_value=np.sign(east) * equator,
                                  edge_weight=10.0 * equator)
    field = solve_field(mesh, constraints)
    triangle, barycentric, position = random_points(mesh)
    directions = field.directions(mesh, triangle, barycentric)
    band = np.abs(position[:, 2]) < 0.05
    cap = position[:, 2] > 0.9
    # At the equator the edges' pull (g = 1) and the unit source's flux (|u| ≈ 0.56 there, in
    # unit-area units) are comparable, and the edges constrain only the zonal component: ≈ 45°.
    assert 35.0 < np.median(angles(directions[band], np.cross([0.0, 0.0, 1.0], position[band]))) < 55.0
    south = tangent(np.tile([0.0, 0.0, -1.0], (int(cap.sum()), 1)), position[cap])
    assert np.median(angles(directions[cap], south)) < 10.0


def _vertex_directions(field, mesh):
    """(n, 3) the field direction at every point, sampled at a corner of a triangle using it."""
    flat = np.argsort(mesh.triangles.ravel(), kind="stable")
    first = flat[np.searchsorted(mesh.triangles.ravel()[flat], np.arange(mesh.n_points))]
    barycentric = np.zeros((mesh.n_points, 3))
    barycentric[np.arange(mesh.n_points), first % 3] = 1.0
    return field.directions(mesh, first // 3, barycentric)


@pytest.mark.parametrize("kind", ["meridians", "spiral", "edges"])
def test_directions_do_not_depend_on_resolution_or_scale(kind):
    coarse, fine = uv_sphere(16, 8), uv_sphere(32, 16, radius=100.0)
    fields = []
    for mesh in (coarse, fine):
        p = mesh.points[mesh.edges]
        band = (np.abs(p[:, :, 2]) < 1e-9).all(axis=1)
        east = np.sign(np.einsum("ei,ei->e", np.cross([0.0, 0.0, 1.0], p[:, 0]), p[:, 1] - p[:, 0]))
        constraints = {
            "meridians": constraints_for(mesh, vertex=poles(mesh)),
            "spiral": constraints_for(mesh, vertex=poles(mesh), triangle=pole_vortices(mesh, 1.0)),
            "edges": constraints_for(mesh, vertex=poles(mesh), edge_value=east * band, edge_weight=10.0 * band),
        }[kind]
        fields.append(_vertex_directions(solve_field(mesh, constraints), mesh))
    # Coarse points are fine points (the grid halves): compare there, away from the poles.
    match = cKDTree(fine.points / 100.0).query(coarse.points)[1]
    keep = np.abs(coarse.points[:, 2]) < 0.99
    assert np.median(angles(fields[0][keep], fields[1][match][keep])) < 2.0


def test_spiral_pitch_is_set_by_the_ratio_of_strengths():
    mesh = icosphere(3)
    field = solve_field(mesh, constraints_for(mesh, vertex=poles(mesh), triangle=pole_vortices(mesh, 1.0)))
    triangle, barycentric, position = random_points(mesh)
    keep = np.abs(position[:, 2]) < 0.8
    d = field.directions(mesh, triangle[keep], barycentric[keep])
    east = np.cross([0.0, 0.0, 1.0], position[keep])
    south = tangent(np.tile([0.0, 0.0, -1.0], (int(keep.sum()), 1)), position[keep])
    pitch = np.degrees(np.arctan2(np.einsum("hi,hi->h", d, east / np.linalg.norm(east, axis=1, keepdims=True)),
                                  np.einsum("hi,hi->h", d, south / np.linalg.norm(south, axis=1, keepdims=True))))
    # equal unit flux and circulation: |u_east| = |u_south| everywhere, a 45° spiral
    assert abs(np.median(pitch) - 45.0) < 2.0


def test_torus_with_source_and_sink():
    mesh = torus()
    vertex = np.zeros(mesh.n_points)
    vertex[np.argmax(mesh.points[:, 0])] = -1.0
    vertex[np.argmin(mesh.points[:, 0])] = 1.0
    one_form, unconstrained = solve_one_form(mesh, constraints_for(mesh, vertex=vertex))
    assert unconstrained == ()
    np.testing.assert_allclose(dec.d0(mesh).T @ (dec.star1(mesh) * one_form), vertex, atol=1e-7)
    np.testing.assert_allclose(dec.d1(mesh) @ one_form, 0.0, atol=1e-7)
    field = solve_field(mesh, constraints_for(mesh, vertex=vertex))
    triangle, barycentric, position = random_points(mesh)
    directions = field.directions(mesh, triangle, barycentric)
    assert_usable(directions, field.normals(mesh, triangle, barycentric))
    # from the source at +x the flow goes round both halves of the ring to the sink at −x:
    # counter-clockwise about z where y > 0, clockwise where y < 0
    side = np.abs(position[:, 1]) > 0.3
    east = np.cross([0.0, 0.0, 1.0], position[side])
    assert np.mean(np.sign(np.einsum("hi,hi->h", directions[side], east)) == np.sign(position[side, 1])) > 0.95


def test_unconstrained_component_gets_the_fallback_and_is_reported():
    body = icosphere(2)
    eye = icosphere(1, radius=0.2)
    mesh = merged(body, build_trimesh(eye.points + [3.0, 0.0, 0.0], np.full(len(eye.triangles), 3),
                                      eye.triangles.ravel()))
    vertex = np.zeros(mesh.n_points)
    vertex[:body.n_points] = poles(body)
    field = solve_field(mesh, constraints_for(mesh, vertex=vertex), fallback=(0.0, -1.0, 0.0))
    assert field.unconstrained_components == (1,)
    on_eye = np.flatnonzero(mesh.triangle_component == 1)
    barycentric = np.full((len(on_eye), 3), 1.0 / 3.0)
    directions = field.directions(mesh, on_eye, barycentric)
    normals = field.normals(mesh, on_eye, barycentric)
    np.testing.assert_allclose(directions, tangent_fallback(normals, np.array([0.0, -1.0, 0.0])), atol=1e-12)
    assert_usable(directions, normals)
    assert np.all(solve_one_form(mesh, constraints_for(mesh, vertex=vertex))[0][body.n_edges:] == 0.0)


def test_degenerate_and_obtuse_triangles_do_not_break_the_solve():
    plane = grid_plane(8, 8)
    rng = np.random.default_rng(5)
    points = plane.points + np.c_[rng.uniform(-0.05, 0.05, (plane.n_points, 2)), np.zeros(plane.n_points)]
    points[40] = points[41]                      # collapses two quads' triangles to zero area
    mesh = build_trimesh(points, plane.face_vertex_counts, plane.face_vertex_indices)
    assert (~geometry.valid_triangles(mesh)).any() and (dec.star1(mesh) < 0).any()
    vertex = np.zeros(mesh.n_points)
    vertex[10], vertex[70] = -1.0, 1.0
    triangle = np.zeros(len(mesh.triangles))
    triangle[30] = 1.0
    for method in ("direct", "split", "dense"):
        field = solve_field(mesh, constraints_for(mesh, vertex=vertex, triangle=triangle), method=method)
        t = np.arange(len(mesh.triangles)).repeat(4)
        b = np.tile([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1 / 3, 1 / 3, 1 / 3]], (len(mesh.triangles), 1))
        assert_usable(field.directions(mesh, t, b), field.normals(mesh, t, b))


def test_split_path_matches_the_direct_solve():
    mesh = icosphere(4)
    constraints = constraints_for(mesh, vertex=poles(mesh), triangle=pole_vortices(mesh, 0.7))
    triangle, barycentric, _ = random_points(mesh)
    reference = solve_field(mesh, constraints, method="direct").directions(mesh, triangle, barycentric)
    fast = solve_field(mesh, constraints, method="split").directions(mesh, triangle, barycentric)
    assert angles(fast, reference).max() < 0.5


@pytest.mark.parametrize("shape", ["sphere", "disc"])
def test_dense_split_matches_the_direct_solve(shape):
    # A closed sphere (the triangle problem is grounded) and an open disc (it is not), both with
    # sources, sinks and vortices; the dense path is what small spheres and discs take.
    mesh = icosphere(3) if shape == "sphere" else grid_plane(16, 16, 2.0)
    vertex = poles(mesh) if shape == "sphere" else np.zeros(mesh.n_points)
    triangle = pole_vortices(mesh, 0.7) if shape == "sphere" else np.zeros(len(mesh.triangles))
    if shape == "disc":
        vertex[40], vertex[200] = -1.0, 1.0
        triangle[100] = 0.5
    constraints = constraints_for(mesh, vertex=vertex, triangle=triangle)
    reference, _ = solve_one_form(mesh, constraints, method="direct")
    dense, _ = solve_one_form(mesh, constraints, method="dense")
    assert np.linalg.norm(dense - reference) < 1e-6 * np.linalg.norm(reference)
    assert solve.DENSE_MAX_UNKNOWNS >= len(mesh.triangles)      # "auto" takes it here
    auto, _ = solve_one_form(mesh, constraints)
    assert np.array_equal(auto, dense)


def test_cg_path_matches_the_direct_solve_with_edge_constraints():
    mesh = uv_sphere(48, 24)
    p = mesh.points[mesh.edges]
    band = (np.abs(p[:, :, 2]) < 1e-9).all(axis=1)
    constraints = constraints_for(mesh, vertex=poles(mesh), edge_value=band * 1.0, edge_weight=10.0 * band)
    triangle, barycentric, _ = random_points(mesh)
    reference = solve_field(mesh, constraints, method="direct").directions(mesh, triangle, barycentric)
    iterative = solve_field(mesh, constraints, method="cg").directions(mesh, triangle, barycentric)
    assert angles(iterative, reference).max() < 0.5


def _equator_edges(mesh):
    """The edges lying on the z = 0 circle(s), valued +1 when they run eastwards (about +z)."""
    p = mesh.points[mesh.edges]
    on = (np.abs(p[:, :, 2]) < 1e-9).all(axis=1)
    east = np.cross([0.0, 0.0, 1.0], p.mean(axis=1))
    sign = np.sign(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], east))
    return on * sign, 10.0 * on


def test_edge_cg_matches_the_direct_solve_on_a_torus():
    # Genus 1: the preconditioner's gradient and curl parts miss the two harmonic forms, which the
    # Jacobi part and the outer iteration must still find.
    mesh = torus(48, 24)
    value, weight = _equator_edges(mesh)
    assert weight.sum() > 0
    vertex = np.zeros(mesh.n_points)
    vertex[np.argmax(mesh.points[:, 0])], vertex[np.argmin(mesh.points[:, 0])] = -1.0, 1.0
    constraints = constraints_for(mesh, vertex=vertex, edge_value=value, edge_weight=weight)
    triangle, barycentric, _ = random_points(mesh)
    reference = solve_field(mesh, constraints, method="direct").directions(mesh, triangle, barycentric)
    iterative = solve_field(mesh, constraints, method="cg").directions(mesh, triangle, barycentric)
    assert angles(iterative, reference).max() < 0.5


@pytest.mark.parametrize("edges", [False, True])
def test_small_meshes_with_harmonic_forms_or_edges_take_the_dense_cg(edges):
    # A small torus (genus 1): without edge constraints the split would miss its harmonic part, with
    # them the split ignores them; the edge CG with dense scalar solves gives the direct answer.
    mesh = torus(24, 12)
    assert solve.is_small(mesh) and harmonic.harmonic_form_count(mesh) == 2
    vertex = np.zeros(mesh.n_points)
    vertex[np.argmax(mesh.points[:, 0])], vertex[np.argmin(mesh.points[:, 0])] = -1.0, 1.0
    value, weight = _equator_edges(mesh) if edges else (None, None)
    constraints = constraints_for(mesh, vertex=vertex, edge_value=value, edge_weight=weight)
    reference, _ = solve_one_form(mesh, constraints, method="direct")
    dense, iterations = edge_cg.edge_cg(mesh, constraints, dense=True)
    assert np.linalg.norm(dense - reference) < 1e-5 * np.linalg.norm(reference)
    assert iterations <= 30
    triangle, barycentric, _ = random_points(mesh)
    auto = solve_field(mesh, constraints).directions(mesh, triangle, barycentric)
    direct = solve_field(mesh, constraints, method="direct").directions(mesh, triangle, barycentric)
    assert angles(auto, direct).max() < 0.5


def test_a_small_mesh_with_many_holes_is_solved_directly():
    # 25 holes: more harmonic forms than the edge CG resolves exactly, so "auto" takes the LU.
    plane = grid_plane(11, 11, 1.0)
    quads = plane.face_vertex_indices.reshape(-1, 4)
    i, j = np.divmod(np.arange(len(quads)), 11)
    keep = ~((i % 2 == 1) & (j % 2 == 1))
    mesh = build_trimesh(plane.points, np.full(int(keep.sum()), 4), quads[keep].ravel())
    assert harmonic.harmonic_form_count(mesh) == 25 > edge_cg.MAX_HARMONIC_FORMS
    vertex = np.zeros(mesh.n_points)
    vertex[0], vertex[-1] = -1.0, 1.0
    constraints = constraints_for(mesh, vertex=vertex)
    reference, _ = solve_one_form(mesh, constraints, method="direct")
    assert np.array_equal(solve_one_form(mesh, constraints)[0], reference)


@pytest.mark.parametrize("cg, most", [(edge_cg.edge_cg, 24), (edge_cg.split_cg, 20)], ids=["vector", "split"])
def test_edge_cg_iterations_do_not_grow_with_the_resolution(cg, most):
    # Jacobi CG needed 187 → 356 iterations from level 4 to 5 (and ~1200 at level 7); both
    # preconditioners keep the count about constant.
    counts = []
    for level in (3, 5):
        mesh = icosphere(level)
        on, eastwards = equator_edges(mesh.points, mesh.edges, up=2)
        constraints = constraints_for(mesh, vertex=poles(mesh), edge_weight=10.0 * on,
                                      edge_value=on * np.where(eastwards, 1.0, -1.0))
        one_form, iterations = cg(mesh, constraints)
        reference = equation1.solve_direct(mesh, constraints)
        assert np.linalg.norm(one_form - reference) < 1e-5 * np.linalg.norm(reference)
        counts.append(iterations)
    assert max(counts) <= most, counts


def test_wrong_constraint_sizes_are_a_clear_error():
    mesh = icosphere(1)
    with pytest.raises(ConstraintError, match="vertex"):
        solve_one_form(mesh, constraints_for(mesh, vertex=np.zeros(3)))
    with pytest.raises(ConstraintError, match="negative"):
        solve_one_form(mesh, constraints_for(mesh, edge_weight=-np.ones(mesh.n_edges)))


def test_harmonic_forms_are_told_apart_by_the_euler_characteristic():
    assert harmonic.harmonic_form_count(icosphere(2)) == 0        # sphere, χ = 2
    assert harmonic.harmonic_form_count(grid_plane(4, 4)) == 0    # disc, χ = 1
    assert harmonic.harmonic_form_count(torus(12, 6)) == 2        # torus, χ = 0
    assert harmonic.harmonic_form_count(merged(icosphere(1), torus(12, 6))) == 2
