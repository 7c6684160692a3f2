"""Equation 1 with edge constraints: flexible CG, preconditioned by M's inverse in the split's terms
or, on spheres and discs of well-shaped triangles, by piecewise-linear vector fields (an
auxiliary-space preconditioner).

Started from the split's solution of the vertex (and triangle) constraints; its iteration count does
not grow with the resolution (see :func:`edge_cg`). When it is used: :mod:`usd_hairfield.field.solve`.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..mesh import geometry
from ..mesh.topology import TriMesh
from . import dec, equation1, split
from .constraints import FieldConstraints
from .harmonic import harmonic_basis, harmonic_form_count
from .multigrid import MAX_CG_ITERATIONS, warn_unconverged
from .split import SOLVE_THREADS, remove_group_means

#: Relative residual of the scalar solves inside the split preconditioner: looser costs more outer
#: iterations than it saves in inner ones (1e-1 takes 19 where 1e-2 takes 11, for as many multigrid
#: cycles in all; 3e-2 saved cycles on a 123k-edge sphere but not on a 492k-edge one).
INNER_RTOL = 1e-2
#: Relative residual of the CG itself (figures of the split preconditioner; the vector one's are in
#: :func:`vector_field_cg`). Against the CG run to 1e-10, on spheres with every constraint
#: kind (a source, a sink, a vortex, the equator line) the directions differ by 0.002° / 0.003°
#: (median) and 0.04° / 0.23° (max) at 123k / 492k edges, invisible in a coat, for 6 outer iterations
#: at both sizes. 1e-5 takes 5 but moves directions by up to 0.8° at 492k edges, 5° at 2M.
EDGE_CG_RTOL = 1e-6
#: ... and of the split that starts it: only a start, so looser than the CG's own (from 1e-6 or
#: 1e-4 the CG takes the same iterations at 123k and 492k edges; 1e-3, in single precision, took one
#: more at 123k, and single V-cycle sweeps in the inner solves one more there too).
EDGE_CG_START_RTOL = 1e-4
#: The preconditioner solves the harmonic forms exactly up to this many of them (finding each costs
#: two scalar solves); beyond it they are left to the iteration.
MAX_HARMONIC_FORMS = 16
#: Weight of the Jacobi part of the vector-field preconditioner (``weight / diag A``). On a level-5
#: icosphere with every constraint kind 0.5 took 23 outer iterations, 0.8 20, 1.0 19 but stopped 7
#: times further from the direct solve (1.7e-5 against 2.5e-6, relative), 1.3 21.
VECTOR_JACOBI_WEIGHT = 0.8


def edge_cg(mesh: TriMesh, constraints: FieldConstraints, dense: bool = False) -> tuple[np.ndarray, int]:
    """Equation 1 with edge constraints: ``(one_form, iterations)``.

    Spheres and discs (no harmonic form) of well-shaped triangles (:func:`well_shaped`) without
    ``dense`` take :func:`vector_field_cg`, which needs no triangle problem; the others :func:`split_cg`.
    """
    if dense or harmonic_form_count(mesh) or not well_shaped(mesh):
        return split_cg(mesh, constraints, dense)
    return vector_field_cg(mesh, constraints)


def well_shaped(mesh: TriMesh) -> bool:
    """Whether every triangle is valid and every edge's cot weight ⋆1 lies above the split's clamp
    (:func:`split.clamped_inverse_star1`): the meshes whose A the vector-field preconditioner's
    Jacobi part suits. A grid of right triangles (⋆1 = 0 on its diagonals) is not: with every
    constraint kind a 128 × 128 sheet folded back on itself took 416 of its iterations against 12
    of the split's, a closed plate 0.3 % thick 586 against 24 (a thick one 82 against 22), while
    two icosphere shells 0.3 % apart took 25 against 6, at half the split's time."""
    areas = geometry.triangle_areas(mesh)
    valid = geometry.valid_triangles(mesh, areas)
    star1 = dec.star1(mesh, valid)
    return bool(valid.all()) and split.unclamped(star1, split.clamped_inverse_star1(star1))


def vector_field_cg(mesh: TriMesh, constraints: FieldConstraints) -> tuple[np.ndarray, int]:
    """Equation 1 with edge constraints on a mesh without harmonic forms: ``(one_form, iterations)``.

    Hiptmair–Xu auxiliary-space preconditioning (SIAM J. Numer. Anal. 45(6), 2007): M is a Hodge
    Laplacian on 1-forms, spectrally close to the vector Laplacian of the field's three ambient
    components, so ``P = w diag(A)⁻¹ + Π V Πᵀ`` with Π the 1-form of a piecewise-linear vector field
    (:func:`dec.vector_one_form`, (e, 3n)) and V one V-cycle of the cotangent Laplacian L per component.
    The Jacobi part takes the oscillating 1-forms Π cannot make (the edges' penalty among them, on
    A's diagonal), the V-cycles the smooth ones. P is a fixed linear map, one vertex hierarchy serves
    it and the start, and no triangle problem is built: where the split preconditioner takes 6–7
    outer iterations of two L and two triangle solves each (~19 V-cycles), this takes 22–23 of
    three V-cycles on spheres from 30k to 2M edges, its directions within 0.0004° (median) and
    0.006° (max) of the direct solve at 123k edges. The start is the split of the vertex constraints
    alone: the CG makes the vortices' part too. The Jacobi part suits shape-regular triangles only:
    meshes with cot weights under the clamp take :func:`split_cg` (:func:`well_shaped`).
    """
    with ThreadPoolExecutor(1) as background:
        # Equation 1's operator is built while the vertex problem is (the products release the GIL).
        operator = background.submit(equation1.operator, mesh, constraints, False)
        problems = split.scalar_problems(mesh, with_triangles=False, dense=False)
        Pi = dec.vector_one_form(mesh)
        A, diagonal, rhs = operator.result()
    vertex_only = dataclasses.replace(constraints, triangle=np.zeros_like(constraints.triangle))
    x = split.split_one_form(mesh, vertex_only, problems, EDGE_CG_START_RTOL)
    PiT, jacobi, n = Pi.T.tocsr(), VECTOR_JACOBI_WEIGHT / diagonal, mesh.n_points

    def precondition(r: np.ndarray) -> np.ndarray:
        # One component after the other: the V-cycles share the hierarchy's coarse LU, and scipy's
        # lu_solve on one factorisation from two threads at once sometimes returns wrong values.
        u = (PiT @ r).reshape(n, 3)
        u = np.column_stack([problems.solve_vertex.v_cycle(u[:, k]) for k in range(3)])
        return jacobi * r + Pi @ u.ravel()

    return _flexible_cg(A, rhs, x, precondition)


def split_cg(mesh: TriMesh, constraints: FieldConstraints, dense: bool = False) -> tuple[np.ndarray, int]:
    """Equation 1 with edge constraints, preconditioned in the split's terms: ``(one_form, iterations)``.

    The preconditioner is M's own inverse in the split's terms, plus Jacobi for what the split
    misses (degenerate triangles, clamped cot weights, harmonic forms beyond ``MAX_HARMONIC_FORMS``;
    :func:`split_inverse_is_exact`). On a sphere or disc every 1-form is ``d0 α + D d1ᵀ β`` and the
    two parts are M-orthogonal (``d1 d0 = 0``), with ``d0ᵀ M d0 = L ⋆0⁻¹ L`` and
    ``(D d1ᵀ)ᵀ M (D d1ᵀ) = K ⋆2 K`` when D = ⋆1⁻¹; so
    ``M⁻¹ = d0 L⁻¹ ⋆0 L⁻¹ d0ᵀ + D d1ᵀ K⁻¹ ⋆2⁻¹ K⁻¹ d1 D``. Each L⁻¹ and K⁻¹ is a loose multigrid CG
    (``INNER_RTOL``) — or, with ``dense``, a dense solve (the small-mesh backend; d0 and d1 are then
    applied with numpy) — so the preconditioner may vary a little from one application to the next
    and the outer CG is the flexible (Polak–Ribière) one. Its iteration count does not grow with the
    resolution (6–8 from 30k to 2M edges on a sphere with every constraint kind, against 356–1193
    for Jacobi CG from 30k to 491k).
    """
    with ThreadPoolExecutor(1) as background:
        # Equation 1's operator (a second or so at a million faces) is built while the scalar
        # problems are: the vertex problem's set-up ends well before the triangle problem's.
        operator = background.submit(equation1.operator, mesh, constraints, dense)
        problems = split.scalar_problems(mesh, with_triangles=True, dense=dense)
        A, diagonal, rhs = operator.result()
    x = split.split_one_form(mesh, constraints, problems, EDGE_CG_START_RTOL)
    D, D0, D1 = problems.inverse_star1, problems.d0, problems.d1
    count = harmonic_form_count(mesh)
    # M vanishes on the harmonic forms, where only the edges' (weak) pull and the regularisation hold
    # the solution: without them in the preconditioner CG stops on the residual far from the answer.
    harmonic = harmonic_basis(problems, count) if 0 < count <= MAX_HARMONIC_FORMS else np.zeros((len(x), 0))
    harmonic_matrix = harmonic.T @ np.column_stack([A(h) for h in harmonic.T] or [np.zeros((len(x), 0))])
    # Where the split's parts are M's own inverse, Jacobi only spreads the spectrum: PA = I + M⁻¹ZᵀWZ
    # lies in [1, 3.1] on spheres with an equator line, and the Jacobi part adds D⁻¹M's [0, ~4].
    jacobi = 0.0 if split_inverse_is_exact(problems, count) else 1.0 / diagonal

    def gradient_part(r: np.ndarray) -> np.ndarray:
        alpha = remove_group_means(problems.solve_vertex(D0.T @ r, INNER_RTOL), problems.vertex_groups,
                                   problems.star0)
        return D0 @ problems.solve_vertex(problems.star0 * alpha, INNER_RTOL)

    def curl_part(r: np.ndarray) -> np.ndarray:
        beta = remove_group_means(problems.solve_triangle(D1 @ (D * r), INNER_RTOL),
                                  problems.triangle_groups, problems.areas, keep=problems.open_group)
        return D * (D1.T @ problems.solve_triangle(problems.areas * beta, INNER_RTOL))

    with ThreadPoolExecutor(SOLVE_THREADS) as threads:
        def precondition(r: np.ndarray) -> np.ndarray:
            # The two parts are independent scalar solves; scipy's sparse products release the GIL.
            curl = threads.submit(curl_part, r)
            out = jacobi * r + gradient_part(r)
            if harmonic.shape[1]:
                out += harmonic @ np.linalg.solve(harmonic_matrix, harmonic.T @ r)
            return out + curl.result()

        return _flexible_cg(A, rhs, x, precondition)


def split_inverse_is_exact(problems: split.ScalarProblems, harmonic_count: int) -> bool:
    """Whether the preconditioner's split parts (and harmonic forms) invert M on every 1-form: no
    degenerate triangle is left out of the triangle problem, D is ⋆1⁻¹ itself (no cot weight under
    the clamp) and every harmonic form is resolved exactly. Otherwise some 1-forms are reached only
    by the Jacobi part."""
    return bool(problems.valid.all() and harmonic_count <= MAX_HARMONIC_FORMS
                and split.unclamped(problems.star1, problems.inverse_star1))


def _flexible_cg(A, rhs: np.ndarray, x: np.ndarray, precondition) -> tuple[np.ndarray, int]:
    """Flexible (Polak–Ribière) preconditioned CG of ``A(x) = rhs`` from ``x`` to ``EDGE_CG_RTOL``:
    ``(x, iterations)``."""
    goal = EDGE_CG_RTOL * np.linalg.norm(rhs)
    r = rhs - A(x)
    z = precondition(r)
    p, rz = z.copy(), r @ z
    for iteration in range(1, MAX_CG_ITERATIONS + 1):
        Ap = A(p)
        step = rz / (p @ Ap)
        x += step * p
        r_next = r - step * Ap
        if np.linalg.norm(r_next) <= goal:
            return x, iteration
        z_next = precondition(r_next)
        p = z_next + (r_next @ (z_next - z)) / rz * p
        r, z, rz = r_next, z_next, r_next @ z_next
    warn_unconverged(MAX_CG_ITERATIONS)
    return x, MAX_CG_ITERATIONS
