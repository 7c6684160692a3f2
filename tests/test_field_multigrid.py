"""The multigrid's aggregation follows the surface, not space: close shells, folds and thin plates.

Iteration counts, not wall times: they are what the aggregation changes, and they are the same on any
machine. Cubes of space alone took 162 and 318 CG iterations (vertex and triangle problem) on the
close shells below where their far-apart twin takes 13 and 17.
"""

import numpy as np
import pytest

from meshes import folded_sheet, thin_plate, two_shells
from usd_hairfield.field import FieldConstraints, solve_one_form, split
from usd_hairfield.mesh.topology import build_trimesh


def iterations(mesh):
    """CG iterations of the vertex and the triangle problem for seeded random right-hand sides."""
    problems = split.sparse_problems(mesh, with_triangles=True)
    rng = np.random.default_rng(1)
    vertex = split.remove_group_means(rng.standard_normal(mesh.n_points), problems.vertex_groups,
                                      np.ones(mesh.n_points))
    triangle = split.remove_group_means(rng.standard_normal(len(problems.areas)), problems.triangle_groups,
                                        np.ones(len(problems.areas)), keep=problems.open_group)
    problems.solve_vertex(vertex, split.CG_RTOL)
    problems.solve_triangle(triangle, split.CG_RTOL)
    return np.array([problems.solve_vertex.iterations, problems.solve_triangle.iterations])


@pytest.mark.parametrize("close, twin", [
    (lambda: two_shells(5), lambda: two_shells(5, apart=True)),
    (lambda: folded_sheet(64), lambda: folded_sheet(64, folded=False)),
    (lambda: thin_plate(64), lambda: thin_plate(64, thickness=0.5)),
], ids=["shells-0.3%-apart", "folded-sheet", "thin-plate"])
def test_surfaces_close_to_themselves_solve_in_about_the_iterations_of_their_far_twins(close, twin):
    near, far = iterations(close()), iterations(twin())
    assert np.all(near <= 1.5 * far), (near, far)


def test_close_shells_get_the_field_of_the_same_shells_far_apart():
    vertex = np.zeros(two_shells(5).n_points)
    half = len(vertex) // 2
    vertex[[0, half - 1, half, 2 * half - 1]] = [-1.0, 1.0, -1.0, 1.0]       # a source and a sink on each

    def one_form(mesh):
        constraints = FieldConstraints.none(mesh.n_points, len(mesh.triangles), mesh.n_edges)
        constraints.vertex[:] = vertex
        return solve_one_form(mesh, constraints, method="split")[0]

    near, far = one_form(two_shells(5)), one_form(two_shells(5, apart=True))
    np.testing.assert_allclose(near, far, atol=1e-6 * np.abs(far).max())


def test_many_separate_triangles_still_coarsen():
    """2,000 scattered triangles: no cube joins two of them by the graph, so space must (else the
    triangle problem's coarsening never ends). The vertex problem takes as many iterations as with
    cubes alone (87 against 90): its thousands of grounded pieces, not the aggregation, set them."""
    rng = np.random.default_rng(0)
    corners = rng.uniform(0.0, 10.0, (2000, 1, 3)) + rng.uniform(0.0, 0.1, (2000, 3, 3))
    mesh = build_trimesh(corners.reshape(-1, 3), np.full(2000, 3), np.arange(6000))
    assert np.all(iterations(mesh) < [100, 5])
