"""The edge CG with every constraint kind: how much work it takes and how close it lands (issue 16).

Work is counted in outer iterations and scalar (multigrid) solves, never in seconds.
"""

import numpy as np
import pytest

from meshes import equator_edges, folded_sheet, grid_plane, icosphere, thin_plate, two_shells
from test_field_solve import angles, constraints_for, poles, random_points
from usd_hairfield.field import edge_cg, equation1, interpolate_field, multigrid, split


def every_kind(mesh):
    """A source and a sink at the poles, a vortex on the equator at +x and the equator's edges
    eastwards at W = 10: every constraint kind on one sphere."""
    on, eastwards = equator_edges(mesh.points, mesh.edges, up=2)
    triangle = np.zeros(len(mesh.triangles))
    triangle[np.argmax(mesh.points[mesh.triangles].mean(axis=1)[:, 0])] = 1.0
    return constraints_for(mesh, vertex=poles(mesh), triangle=triangle, edge_weight=10.0 * on,
                           edge_value=on * np.where(eastwards, 1.0, -1.0))


def directions(mesh, one_form):
    triangle, barycentric, _ = random_points(mesh)
    return interpolate_field(mesh, one_form, ()).directions(mesh, triangle, barycentric)


def test_every_kind_takes_few_outer_iterations_of_three_v_cycles(monkeypatch):
    # The vector-field preconditioner: one scalar solve (the start's) and three V-cycles an iteration
    # (one per ambient component), no triangle problem; 22–23 iterations at levels 5 to 8.
    mesh = icosphere(6)
    constraints = every_kind(mesh)
    solves, cycles = [], []
    solve, cycle = multigrid.GroundedSolver.__call__, multigrid.GroundedSolver.v_cycle
    monkeypatch.setattr(multigrid.GroundedSolver, "__call__",
                        lambda self, rhs, rtol: solves.append(rtol) or solve(self, rhs, rtol))
    monkeypatch.setattr(multigrid.GroundedSolver, "v_cycle", lambda self, rhs: cycles.append(1) or cycle(self, rhs))
    one_form, iterations = edge_cg.edge_cg(mesh, constraints)
    assert iterations <= 24
    assert len(solves) == 1 and len(cycles) == 3 * iterations
    # ... and it lands where the split-preconditioned CG run far tighter does.
    monkeypatch.setattr(edge_cg, "EDGE_CG_RTOL", 1e-10)
    reference, _ = edge_cg.split_cg(mesh, constraints)
    difference = angles(directions(mesh, one_form), directions(mesh, reference))
    assert np.median(difference) < 0.01 and difference.max() < 0.5


def test_the_split_preconditioner_takes_few_outer_iterations_and_scalar_solves(monkeypatch):
    # With the Jacobi term in the preconditioner this took 9 outer iterations (38 scalar solves):
    # where the split inverts M exactly the preconditioned spectrum is [1, 3.1] and it takes 6.
    mesh = icosphere(6)
    constraints = every_kind(mesh)
    solves = []
    solve = multigrid.GroundedSolver.__call__
    monkeypatch.setattr(multigrid.GroundedSolver, "__call__",
                        lambda self, rhs, rtol: solves.append(rtol) or solve(self, rhs, rtol))
    one_form, iterations = edge_cg.split_cg(mesh, constraints)
    assert iterations <= 7
    assert len(solves) == 2 + 4 * iterations <= 30        # the start's two, then two L and two K each
    reference = edge_cg.edge_cg(mesh, constraints)[0]
    difference = angles(directions(mesh, one_form), directions(mesh, reference))
    assert np.median(difference) < 0.01 and difference.max() < 0.5


def sheet_kinds(mesh):
    """A source and a sink at opposite corners of a sheet's bounding box, a vortex near one corner
    and a line of edges across the middle (|y - mid| small, running along x) at W = 10."""
    p, e = mesh.points, mesh.edges
    diagonal = p[:, 0] + p[:, 1]
    vertex = np.zeros(len(p))
    vertex[np.argmin(diagonal)], vertex[np.argmax(diagonal)] = 1.0, -1.0
    centre = p[mesh.triangles].mean(axis=1)
    triangle = np.zeros(len(mesh.triangles))
    triangle[np.argmin(((centre[:, :2] - 0.3) ** 2).sum(axis=1))] = 1.0
    middle, tangent = p[e].mean(axis=1), p[e[:, 1]] - p[e[:, 0]]
    on = (np.abs(middle[:, 1] - np.median(p[:, 1])) < 0.01) & (np.abs(tangent[:, 0]) > 0.5 * np.linalg.norm(tangent, axis=1))
    return constraints_for(mesh, vertex=vertex, triangle=triangle, edge_weight=10.0 * on,
                           edge_value=on * np.sign(tangent[:, 0]))


@pytest.mark.parametrize("mesh, vector", [
    (lambda: two_shells(4), True),                 # well-shaped: the vector-field preconditioner
    (lambda: folded_sheet(32), False),             # grids of right triangles: the split one
    (lambda: thin_plate(32), False),
], ids=["shells-0.3%-apart", "folded-sheet", "thin-plate"])
def test_every_kind_on_close_shells_folds_and_thin_plates_takes_few_iterations(mesh, vector):
    # The vector-field preconditioner took 416 iterations on a 128 x 128 folded sheet and 586 on a
    # plate 0.3 % thick, where the split one takes 12 and 24: meshes with cot weights under the
    # clamp take the split.
    mesh = mesh()
    assert edge_cg.well_shaped(mesh) is vector
    _, iterations = edge_cg.edge_cg(mesh, sheet_kinds(mesh))
    assert iterations <= (30 if vector else 25)


def test_every_kind_matches_the_direct_solve():
    mesh = icosphere(5)
    constraints = every_kind(mesh)
    reference = directions(mesh, equation1.solve_direct(mesh, constraints))
    for cg in (edge_cg.edge_cg, edge_cg.split_cg):
        difference = angles(directions(mesh, cg(mesh, constraints)[0]), reference)
        assert np.median(difference) < 0.01 and difference.max() < 0.1


@pytest.mark.parametrize("mesh, exact", [(icosphere(3), True), (grid_plane(8, 8), False)],
                         ids=["sphere", "zero-cot-diagonals"])
def test_the_jacobi_term_stays_where_the_split_misses_some_forms(mesh, exact):
    # The fan-triangulated grid's diagonals have zero cot weight, which D clamps: D is not ⋆1⁻¹.
    problems = split.scalar_problems(mesh, with_triangles=True, dense=False)
    assert edge_cg.split_inverse_is_exact(problems, 0) == exact
    # Harmonic forms beyond those the preconditioner resolves are reached by Jacobi only.
    assert not edge_cg.split_inverse_is_exact(problems, edge_cg.MAX_HARMONIC_FORMS + 1)
