"""DEC operators: a single triangle checked by hand, then invariants on closed and open meshes."""

import numpy as np
import pytest

from meshes import grid_plane, icosphere, single_triangle, torus
from usd_hairfield.field import dec
from usd_hairfield.field.interpolate import barycentric_gradients
from usd_hairfield.mesh import geometry
from usd_hairfield.mesh.topology import build_trimesh


def test_right_triangle_by_hand():
    mesh = single_triangle(((0, 0, 0), (1, 0, 0), (0, 1, 0)))
    np.testing.assert_array_equal(mesh.edges, [[0, 1], [0, 2], [1, 2]])
    np.testing.assert_array_equal(dec.d0(mesh).toarray(), [[-1, 1, 0], [-1, 0, 1], [0, -1, 1]])
    # 0 → 1 along (0,1), 1 → 2 along (1,2), 2 → 0 against (0,2)
    np.testing.assert_array_equal(dec.d1(mesh).toarray(), [[1, -1, 1]])
    np.testing.assert_allclose(dec.star0(mesh), [1 / 6, 1 / 6, 1 / 6], rtol=1e-14)
    # boundary edges: half the cotangent of the one opposite angle (90° opposite (1,2), 45° elsewhere)
    np.testing.assert_allclose(dec.star1(mesh), [0.5, 0.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(dec.star2(mesh), [2.0], rtol=1e-14)


def test_obtuse_triangle_by_hand():
    mesh = single_triangle(((0, 0, 0), (2, 0, 0), (1, 0.5, 0)))
    # angle at (1, 0.5): cot = −0.75; at the two base corners: cot = 2
    np.testing.assert_allclose(dec.corner_cotangents(mesh), [[2.0, 2.0, -0.75]], rtol=1e-14)
    np.testing.assert_allclose(dec.star1(mesh), [-0.375, 1.0, 1.0], rtol=1e-14)   # (0,1), (0,2), (1,2)
    np.testing.assert_allclose(dec.star2(mesh), [2.0], rtol=1e-14)                 # area 0.5
    np.testing.assert_allclose(dec.star0(mesh), [1 / 6] * 3, rtol=1e-14)


@pytest.mark.parametrize("mesh", [icosphere(2), torus(), grid_plane(5, 4)], ids=["sphere", "torus", "plane"])
def test_exactness_and_kernel(mesh):
    assert abs(dec.d1(mesh) @ dec.d0(mesh)).max() == 0
    assert np.abs(dec.d0(mesh) @ np.ones(mesh.n_points)).max() == 0


def _jittered_plane(seed=1, amount=0.3):
    plane = grid_plane(8, 8)
    rng = np.random.default_rng(seed)
    points = plane.points + np.c_[rng.uniform(-amount, amount, (plane.n_points, 2)) / 8, np.zeros(plane.n_points)]
    return build_trimesh(points, plane.face_vertex_counts, plane.face_vertex_indices)


@pytest.mark.parametrize("mesh", [icosphere(2), _jittered_plane()], ids=["sphere", "obtuse-plane"])
def test_laplacian_is_the_p1_stiffness_matrix(mesh):
    # Independent construction: ∫ ∇φ_i · ∇φ_j over each triangle.
    grads = barycentric_gradients(mesh)
    local = geometry.triangle_areas(mesh)[:, None, None] * np.einsum("tai,tbi->tab", grads, grads)
    rows = np.repeat(mesh.triangles, 3, axis=1).ravel()
    cols = np.tile(mesh.triangles, 3).ravel()
    stiffness = np.zeros((mesh.n_points, mesh.n_points))
    np.add.at(stiffness, (rows, cols), local.ravel())
    np.testing.assert_allclose(dec.cotangent_laplacian(mesh).toarray(), stiffness, atol=1e-12)


def test_hodge_laplacian_is_psd_with_obtuse_triangles():
    mesh = _jittered_plane(seed=3, amount=0.45)
    assert (dec.star1(mesh) < 0).any()          # the test needs negative cot weights
    M = dec.hodge_laplacian1(mesh).toarray()
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    eigenvalues = np.linalg.eigvalsh(M)
    assert eigenvalues.min() > -1e-10 * eigenvalues.max()


def test_degenerate_triangle_is_left_out():
    # Triangle 1 is collinear (zero area); triangle 0 is a unit right triangle.
    points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0)]
    mesh = build_trimesh(points, [3, 3], [0, 1, 2, 0, 3, 1])
    np.testing.assert_allclose(dec.star2(mesh), [2.0, 0.0])
    star1 = dec.star1(mesh)
    assert np.isfinite(star1).all()
    edge = {tuple(e): i for i, e in enumerate(mesh.edges)}
    assert star1[edge[(1, 3)]] == 0.0 and star1[edge[(0, 3)]] == 0.0
    star0 = dec.star0(mesh)
    assert np.isfinite(1.0 / star0).all() and star0[3] > 0
    np.testing.assert_allclose(star0[:3], [1 / 6] * 3, rtol=1e-14)
    assert np.isfinite(dec.hodge_laplacian1(mesh).toarray()).all()


@pytest.mark.parametrize("mesh", [icosphere(2), torus(12, 6)], ids=["sphere", "torus"])
def test_vector_one_form_integrates_linear_fields_exactly(mesh):
    # A constant field a is the gradient of p · a, whose 1-form is d0 (p · a); a linear field
    # u = B p integrates along an edge to its midpoint value times the edge vector.
    a = np.array([0.3, -1.2, 0.7])
    Pi = dec.vector_one_form(mesh)
    constant = np.tile(a, (mesh.n_points, 1))
    np.testing.assert_allclose(Pi @ constant.ravel(), dec.d0(mesh) @ (mesh.points @ a), atol=1e-12)
    B = np.random.default_rng(0).standard_normal((3, 3))
    p = mesh.points[mesh.edges]
    expected = np.einsum("ij,ij->i", p.mean(axis=1) @ B.T, p[:, 1] - p[:, 0])
    np.testing.assert_allclose(Pi @ (mesh.points @ B.T).ravel(), expected, atol=1e-12)
