"""The paper's Equation 1: the constrained 1-form (Fisher et al. 2007, eq. 6; SPEC §3).

    (M + Zᵀ W Z) c = ⋆1 d0 s + d1ᵀ ⋆2 r + Zᵀ W c_z,     M = d1ᵀ ⋆2 d1 + ⋆1 d0 ⋆0⁻¹ d0ᵀ ⋆1

Units convention (what :class:`~usd_hairfield.field.constraints.FieldConstraints` values mean)
----------------------------------------------------------------------------------------------
Solving Equation 1 minimises, up to a constant,

    ‖d0ᵀ⋆1 c − ⋆0 s‖²_{⋆0⁻¹} + ‖d1 c − r‖²_{⋆2} + Σ_e W_e (c_e − c_z,e)²,

so the discrete divergence ``d0ᵀ ⋆1 c`` (the net flux of ``c`` *into* each dual cell) is driven towards
``⋆0 s`` and the circulation ``d1 c`` about each triangle towards ``r``.

* ``vertex`` is an **integrated** divergence (a flux, dimensionless): ``s = ⋆0⁻¹ · vertex``. The exact
  part is ``c = d0 α`` with ``L α = vertex − ⋆0 · mean`` (``L = d0ᵀ ⋆1 d0``; the area-weighted mean is
  removed per component because a closed surface cannot hold a net source). ``vertex > 0`` makes ``α`` a
  local maximum, the field flows in: a sink.
* ``triangle`` is an **integrated** circulation (dimensionless): ``r = triangle`` as is, so
  ``d1 c ≈ r`` (area-weighted mean removed on a closed component); ``> 0`` turns counter-clockwise
  about the right-handed normal.
* Both are invariant under scaling (⋆1 is dimensionless, ⋆0 and 1/⋆2 scale alike) and converge under
  subdivision (a point source of total flux q gives ``α ≈ q log r / 2π`` at any resolution), so a
  source plus a vortex gives a spiral of the same pitch at any resolution and scale.
* ``edge_value`` g is the wanted tangential component ``u · t`` along the edge (tail → head) measured
  as if the edge's connected component were scaled to **unit area**; ``edge_weight`` is the user's W
  (per unit length of constrained curve, same units). With ``L_ref = sqrt(component area)`` and ``h_e``
  the edge length, in unit-area units ``c_z,e = g_e h_e / L_ref`` and the penalty
  ``Σ_e W (c_e − c_z,e)² L_ref / h_e ≈ W ∫_curve (u·t − g)² dl``, a line integral that converges
  under subdivision, while ``cᵀ M c`` becomes ``L_ref² cᵀ M c``. We keep M in scene units and divide
  the penalty by ``L_ref²`` instead: ``W_e = W / (L_ref h_e)``, ``c_z,e = g_e h_e / L_ref``.
  The edges constrain only the tangential component. With W = 10 (the schema default) and g = ±1 an
  unopposed edge line is followed to within a few degrees; on a sphere with a unit source and sink
  at the poles, a zonal line on the equator turns the flow there by 45° (the edges' pull and the
  flux are comparable) while the caps stay within ~2° of the meridians: both kinds stay visible.

M is PSD (both terms are ``Bᵀ D B`` with ``D ≥ 0``, whatever the signs of ⋆1) and singular on
surfaces with harmonic 1-forms (genus > 0, several boundary loops): ``REGULARISATION`` × mean(diag M)
on the diagonal picks the solution without a harmonic part unless edge constraints ask for one.

Methods
-------
``"direct"``  SuperLU of the regularised Equation 1 (COLAMD ordering; MMD_AT_PLUS_A is pathological on
    this system). The reference; used for small meshes.
``"split"``   Without edge constraints Equation 1 decouples into two scalar problems (no inverse of ⋆1
    anywhere, so zero/negative cot weights are fine): a particular solution ``c₁ = D d1ᵀ γ`` of
    ``d1 c₁ = r`` with ``(d1 D d1ᵀ) γ = r`` and any positive diagonal D (⋆1⁻¹ clamped: exact when every
    weight is positive), then ``c = c₁ + d0 α`` with ``L α = vertex − d0ᵀ ⋆1 c₁``. This satisfies both
    equations of the Hodge decomposition exactly, so it equals the direct solve on genus-0 surfaces
    (on genus > 0 its harmonic part is ⋆1-orthogonal rather than Euclidean-orthogonal to the
    harmonic forms, a small difference). The scalar problems use CG with a smoothed-aggregation
    multigrid preconditioner: 1.3M triangles with a source and a sink in about 5 s on 2 cores.
``"dense"``   The split with dense LU solves of its two scalar problems (``field/split.py``): spheres and
    discs without edge constraints and at most ``DENSE_MAX_UNKNOWNS`` unknowns, where it equals the
    direct solve; it needs neither scipy nor its import.
``"cg"``      Flexible conjugate gradients on Equation 1 started from the split solution of the vertex
    and triangle constraints, preconditioned by M's inverse in the split's terms (two scalar solves
    for the gradient part, two for the curl part, the harmonic forms exactly, Jacobi for the rest), so
    the iteration count does not grow with the resolution (see :func:`_edge_cg`). On small meshes
    (:func:`is_small`) the scalar solves are dense and no scipy is loaded: ``"auto"`` takes it there
    for edge constraints and for meshes with harmonic forms, where it converges to the direct answer.
"""

from __future__ import annotations

import logging
import os
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConstraintError
from ..mesh import geometry
from ..mesh.topology import TriMesh
from . import dec, split
from .constraints import FieldConstraints
from .split import CG_RTOL, ScalarProblems, remove_group_means

if TYPE_CHECKING:
    from scipy import sparse

#: Diagonal shift of M, relative to its mean diagonal, that removes the harmonic null space.
REGULARISATION = 1e-10
#: Without edge constraints, meshes with harmonic 1-forms (genus > 0, several boundary loops) are
#: solved directly up to this many edges (0.8 s at 30k edges on 2 cores; the split takes 0.7 s at
#: 123k edges where the direct solve takes 7.5 s). Spheres and discs take the split at any size
#: above :data:`SPLIT_MIN_EDGES`: there it equals the direct solve exactly.
DIRECT_MAX_EDGES = 40_000
SPLIT_MIN_EDGES = 5_000
#: With edge constraints the direct solve is used up to this size; beyond it the edge CG is faster
#: (2 shared cores, icospheres with a source, a sink and a line of edges on the equator,
#: ``benchmarks/bench_solver.py --edges``: 30k edges direct 0.63 s, CG 0.52 s; 491k edges CG 4.7 s
#: where Jacobi CG took 16 s; 1.97M edges CG 26 s, Jacobi CG over a minute).
DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS = 10_000
#: Multigrid levels stop coarsening at this many unknowns (solved densely).
COARSE_SIZE = 1500
#: Jacobi sweeps before and after each coarse correction.
SMOOTHING_SWEEPS = 2
MAX_CG_ITERATIONS = 2000
#: Relative residual of the scalar solves inside the edge CG's preconditioner (looser costs more
#: outer iterations: 1e-1 takes 19 where 1e-2 takes 11, for as many multigrid cycles in all).
INNER_RTOL = 1e-2
#: ... and the CG of Equation 1 with edge constraints: against the direct solve at 123k edges the
#: directions differ by 0.001° (median) and 0.07° (max) at 1e-7, 0.0° at 1e-9 for 1.4× the time.
EDGE_CG_RTOL = 1e-7
#: ... and the split that starts it: only a start, so looser than the split's own (1.97M edges:
#: 3.9 → 2.6 s for the start, the CG's iterations unchanged).
EDGE_CG_START_RTOL = 1e-6
#: The edge CG's preconditioner solves the harmonic forms exactly up to this many of them (two scalar
#: solves each to find them); beyond it they are left to the iteration.
MAX_HARMONIC_FORMS = 16
#: Threads of the split's set-up and of the edge CG's preconditioner (vertex and triangle problems
#: side by side).
SOLVE_THREADS = min(2, os.cpu_count() or 1)
#: Scalar problems of at most this many unknowns are solved densely (``split.dense_problems``):
#: the split of small spheres and discs, the edge CG of other small meshes. The mouse (846 points)
#: takes 10 ms and never loads scipy, 0.2 s of a small coat's start-up.
DENSE_MAX_UNKNOWNS = 2000

METHODS = ("auto", "direct", "split", "cg", "dense")


def check_constraints(mesh: TriMesh, constraints: FieldConstraints) -> None:
    """Raise :class:`ConstraintError` when a constraint array has the wrong size or is not finite."""
    expected = {"vertex": mesh.n_points, "triangle": len(mesh.triangles),
                "edge_value": mesh.n_edges, "edge_weight": mesh.n_edges}
    for name, size in expected.items():
        values = np.asarray(getattr(constraints, name))
        if values.shape != (size,):
            raise ConstraintError(f"field constraint '{name}' has shape {values.shape}, expected ({size},)")
        if not np.isfinite(values).all():
            raise ConstraintError(f"field constraint '{name}' has non-finite values")
    if (np.asarray(constraints.edge_weight) < 0).any():
        raise ConstraintError("field constraint 'edge_weight' has negative weights")


def unconstrained_components(mesh: TriMesh, constraints: FieldConstraints) -> tuple[int, ...]:
    """Ids of the connected components that carry triangles but no non-zero constraint at all."""
    k = mesh.n_components
    active = np.bincount(mesh.vertex_component, weights=np.abs(constraints.vertex), minlength=k)
    active += np.bincount(mesh.triangle_component, weights=np.abs(constraints.triangle), minlength=k)
    pull = np.abs(constraints.edge_weight * constraints.edge_value)
    active += np.bincount(mesh.vertex_component[mesh.edges[:, 0]], weights=pull, minlength=k)
    has_triangles = np.bincount(mesh.triangle_component, minlength=k) > 0
    return tuple(int(i) for i in np.flatnonzero(has_triangles & (active == 0)))


def edge_penalty(mesh: TriMesh, constraints: FieldConstraints) -> tuple[np.ndarray, np.ndarray]:
    """The edge constraints in scene units: the diagonal of ``Zᵀ W Z`` and ``c_z``.

    Returns
    -------
    weight : (e,) float64, ``W / (L_ref h_e)`` in 1 / scene units² (0 where unconstrained).
    target : (e,) float64, ``g h_e / L_ref``, the wanted 1-form value (dimensionless).
    """
    component_length = np.sqrt(geometry.component_areas(mesh))
    reference = component_length[mesh.vertex_component[mesh.edges[:, 0]]]
    reference = np.where(reference > 0, reference, 1.0)
    p = mesh.points[mesh.edges]
    # A collapsed edge keeps a finite weight: it can only pin its own (zero-length) 1-form value.
    length = np.maximum(np.linalg.norm(p[:, 1] - p[:, 0], axis=1), 1e-9 * reference)
    weight = np.asarray(constraints.edge_weight, dtype=np.float64) / (reference * length)
    target = np.asarray(constraints.edge_value, dtype=np.float64) * length / reference
    return weight, target


def equation1(mesh: TriMesh, constraints: FieldConstraints) -> tuple[sparse.csr_matrix, np.ndarray]:
    """The regularised system matrix ``M + Zᵀ W Z + εI`` (e × e, CSR) and right-hand side (e,)."""
    from scipy import sparse

    stars, weight, rhs = _equation1_terms(mesh, constraints)
    M = dec.hodge_laplacian1(mesh, stars)
    shift = REGULARISATION * max(M.diagonal().mean(), np.finfo(np.float64).tiny)
    return (M + sparse.diags(weight + shift)).tocsr(), rhs


def _equation1_operator(mesh: TriMesh, constraints: FieldConstraints, dense: bool):
    """Equation 1 as products with the DEC operators, never assembled (for CG: at 2M edges the
    assembly costs 5 s and a product with the assembled matrix more than these four sparse ones).
    ``dense``: small meshes apply d0 and d1 with numpy (:class:`split.Incidence`), without scipy.

    Returns ``(matvec, diagonal, rhs)``; the diagonal is M's own, term by term.
    """
    (star0, star1, star2), weight, rhs = _equation1_terms(mesh, constraints)
    if dense:
        D0, D1 = split.d0_incidence(mesh), split.d1_incidence(mesh)
        D0T, D1T = D0.T, D1.T
    else:
        D0, D1 = dec.d0(mesh), dec.d1(mesh)
        D0T, D1T = D0.T.tocsr(), D1.T.tocsr()
    # (d1ᵀ ⋆2 d1)_ee sums ⋆2 over the edge's triangles; (⋆1 d0 ⋆0⁻¹ d0ᵀ ⋆1)_ee = ⋆1² (1/⋆0 at both ends).
    diagonal = (np.bincount(mesh.tri_edges.ravel(), weights=np.repeat(star2, 3), minlength=mesh.n_edges)
                + star1 ** 2 * (1.0 / star0[mesh.edges]).sum(axis=1))
    shift = REGULARISATION * max(diagonal.mean(), np.finfo(np.float64).tiny)
    diagonal = diagonal + weight + shift

    def matvec(x: np.ndarray) -> np.ndarray:
        return (D1T @ (star2 * (D1 @ x)) + star1 * (D0 @ ((D0T @ (star1 * x)) / star0))
                + (weight + shift) * x)

    return matvec, diagonal, rhs


def _equation1_terms(mesh: TriMesh, constraints: FieldConstraints):
    """``((⋆0, ⋆1, ⋆2), edge weights, right-hand side)`` of Equation 1."""
    areas = geometry.triangle_areas(mesh)
    star0, star1, star2 = dec.star0(mesh, areas), dec.star1(mesh), dec.star2(mesh, areas)
    weight, target = edge_penalty(mesh, constraints)
    rhs = (star1 * (split.d0_incidence(mesh) @ (constraints.vertex / star0))
           + split.d1_incidence(mesh).T @ (star2 * constraints.triangle) + weight * target)
    return (star0, star1, star2), weight, rhs


def solve_direct(mesh: TriMesh, constraints: FieldConstraints) -> np.ndarray:
    """(e,) the 1-form from a sparse LU of Equation 1: the reference solution."""
    from scipy.sparse.linalg import splu

    A, rhs = equation1(mesh, constraints)
    return splu(A.tocsc(), permc_spec="COLAMD").solve(rhs)


def _grounded_solver(A: sparse.csr_matrix, ground: np.ndarray, points: np.ndarray, spacing: float):
    """A solver for a PSD system whose kernel is the constants on some groups of unknowns.

    ``ground`` holds one unknown of each such group (a rhs must sum to 0 over the group). Adding to
    their diagonal makes the matrix definite without changing the solution up to a constant per group:
    the group's rows sum to zero, so the grounded unknown ends up 0. ``points`` (k, 3) and ``spacing``
    (scene units) place the unknowns for the multigrid preconditioner.

    Returns ``solve(rhs, rtol) -> x``: CG preconditioned by a multigrid V-cycle.
    """
    from scipy import sparse
    from scipy.sparse.linalg import LinearOperator, cg

    scale = max(np.abs(A.diagonal()).mean(), np.finfo(np.float64).tiny)
    shift = np.zeros(A.shape[0])
    shift[ground] = scale
    A = (A + sparse.diags(shift)).tocsr()
    precondition = LinearOperator(A.shape, matvec=_multigrid(A, points, spacing), dtype=np.float64)

    def solve(rhs: np.ndarray, rtol: float) -> np.ndarray:
        x, info = cg(A, rhs, rtol=rtol, maxiter=MAX_CG_ITERATIONS, M=precondition)
        _warn_unconverged(info)
        return x

    return solve


def _multigrid(A: sparse.csr_matrix, points: np.ndarray, spacing: float):
    """A symmetric smoothed-aggregation V-cycle for ``A`` (a function rhs → approximate solution).

    Aggregates are the unknowns falling in one cube of a grid three spacings wide (coarser levels
    triple it), so the hierarchy is built with a handful of vectorised sparse products; SuperLU is no
    option at this size (over 10 min for the 164k-point cot Laplacian with MMD_AT_PLUS_A).
    """
    from scipy import sparse
    from scipy.linalg import lu_factor, lu_solve

    levels = []
    cell = 3.0 * spacing
    while A.shape[0] > COARSE_SIZE:
        cube = np.floor((points - points.min(axis=0)) / cell).astype(np.int64)
        size = cube.max(axis=0) + 1
        _, aggregate = np.unique((cube[:, 0] * size[1] + cube[:, 1]) * size[2] + cube[:, 2],
                                 return_inverse=True)
        cell *= 3.0
        n_coarse = int(aggregate.max()) + 1
        if n_coarse > 0.8 * A.shape[0]:
            continue
        inv_diag = 1.0 / A.diagonal()
        omega = 4.0 / (3.0 * _spectral_radius(A, inv_diag))
        T = sparse.csr_matrix((np.ones(A.shape[0]), (np.arange(A.shape[0]), aggregate)),
                              shape=(A.shape[0], n_coarse))
        P = (T - omega * (sparse.diags(inv_diag) @ A @ T)).tocsr()
        levels.append((A, P, P.T.tocsr(), omega * inv_diag))
        counts = np.bincount(aggregate, minlength=n_coarse)[:, None]
        points = (T.T @ points) / counts
        A = (P.T @ A @ P).tocsr()
    coarse = lu_factor(A.toarray())

    def cycle(b: np.ndarray, level: int = 0) -> np.ndarray:
        if level == len(levels):
            return lu_solve(coarse, b)
        A, P, R, smoother = levels[level]
        x = smoother * b
        for _ in range(SMOOTHING_SWEEPS - 1):
            x += smoother * (b - A @ x)
        x += P @ cycle(R @ (b - A @ x), level + 1)
        for _ in range(SMOOTHING_SWEEPS):
            x += smoother * (b - A @ x)
        return x

    return cycle


def _spectral_radius(A: sparse.csr_matrix, inv_diag: np.ndarray) -> float:
    """An upper estimate of the spectral radius of ``D⁻¹ A`` (a few power iterations, seeded)."""
    x = np.random.default_rng(0).standard_normal(A.shape[0])
    for _ in range(12):
        x = inv_diag * (A @ x)
        x /= np.linalg.norm(x)
    return 1.1 * float(np.linalg.norm(inv_diag * (A @ x)))


def _scalar_problems(mesh: TriMesh, with_triangles: bool) -> ScalarProblems:
    """The split's scalar problems as sparse matrices with multigrid CG solvers."""
    from scipy import sparse

    areas = geometry.triangle_areas(mesh)
    valid = geometry.valid_triangles(mesh, areas)
    star0, star1 = dec.star0(mesh, areas), dec.star1(mesh, valid)
    D0 = dec.d0(mesh)
    spacing = float(np.linalg.norm(D0 @ mesh.points, axis=1).mean())      # mean edge length
    D1 = dec.d1(mesh)[np.flatnonzero(valid)]
    D = split.clamped_inverse_star1(star1)

    def triangle_problem():
        K = (D1 @ sparse.diags(D) @ D1.T).tocsr()
        groups, open_group = split.triangle_groups(mesh, valid)
        first = np.unique(groups, return_index=True)[1]
        centroids = sum(geometry.triangle_corners(mesh))[valid] / 3.0
        return groups, open_group, _grounded_solver(K, first[~open_group], centroids, 0.6 * spacing)

    with ThreadPoolExecutor(SOLVE_THREADS) as threads:
        # The two hierarchies are built side by side (the sparse products release the GIL).
        triangles = threads.submit(triangle_problem) if with_triangles else None
        vertex_groups = split.vertex_groups(mesh, star1)
        solve_vertex = _grounded_solver(dec.cotangent_laplacian(mesh, star1),
                                        np.unique(vertex_groups, return_index=True)[1], mesh.points, spacing)
        triangle_groups, open_group, solve_triangle = (
            triangles.result() if triangles else (np.zeros(0, np.int64), np.zeros(0, bool), None))
    return ScalarProblems(D0, star0, star1, vertex_groups, solve_vertex, D1, valid, areas[valid], D,
                          triangle_groups, open_group, solve_triangle)


def solve_split(mesh: TriMesh, constraints: FieldConstraints) -> np.ndarray:
    """(e,) the 1-form of vertex and triangle constraints from two scalar Poisson solves.

    Edge constraints are ignored here (``solve_cg`` adds them); see the module docstring.
    """
    problems = _scalar_problems(mesh, split.needs_triangle_problem(mesh, constraints))
    return split.split_one_form(mesh, constraints, problems)


def solve_dense(mesh: TriMesh, constraints: FieldConstraints) -> np.ndarray:
    """(e,) the split with dense LU solves (small meshes; edge constraints are ignored)."""
    problems = split.dense_problems(mesh, split.needs_triangle_problem(mesh, constraints))
    return split.split_one_form(mesh, constraints, problems)


def solve_cg(mesh: TriMesh, constraints: FieldConstraints) -> np.ndarray:
    """(e,) Equation 1 by preconditioned flexible CG, started from the split: with dense scalar
    solves on small meshes (:func:`is_small`), multigrid ones on large."""
    return _edge_cg(mesh, constraints, dense=is_small(mesh))[0]


def is_small(mesh: TriMesh) -> bool:
    """Whether both scalar problems have at most ``DENSE_MAX_UNKNOWNS`` unknowns (dense solves)."""
    return max(mesh.n_points, len(mesh.triangles)) <= DENSE_MAX_UNKNOWNS


def _edge_cg(mesh: TriMesh, constraints: FieldConstraints, dense: bool = False) -> tuple[np.ndarray, int]:
    """Equation 1 with edge constraints: ``(one_form, iterations)``.

    The preconditioner is M's own inverse in the split's terms, plus Jacobi for the rest (the edges'
    penalty, harmonic forms). On a sphere or disc every 1-form is ``d0 α + D d1ᵀ β`` and the two parts
    are M-orthogonal (``d1 d0 = 0``), with ``d0ᵀ M d0 = L ⋆0⁻¹ L`` and ``(D d1ᵀ)ᵀ M (D d1ᵀ) = K ⋆2 K``
    when D = ⋆1⁻¹; so ``M⁻¹ = d0 L⁻¹ ⋆0 L⁻¹ d0ᵀ + D d1ᵀ K⁻¹ ⋆2⁻¹ K⁻¹ d1 D``. Each L⁻¹ and K⁻¹ is a
    loose multigrid CG (``INNER_RTOL``) — or, with ``dense``, a dense solve — so the preconditioner
    may vary a little from one application to the next and the outer CG is the flexible
    (Polak–Ribière) one. Its iteration count does not grow with the resolution (9–11 from 30k to
    491k edges, against 356–1193 for Jacobi CG).
    """
    A, diagonal, rhs = _equation1_operator(mesh, constraints, dense)
    problems = split.dense_problems(mesh, True) if dense else _scalar_problems(mesh, with_triangles=True)
    x = split.split_one_form(mesh, constraints, problems, EDGE_CG_START_RTOL)
    D, D0, D1 = problems.inverse_star1, problems.d0, problems.d1
    count = harmonic_form_count(mesh)
    # M vanishes on the harmonic forms, where only the edges' (weak) pull and the regularisation hold
    # the solution: without them in the preconditioner CG stops on the residual far from the answer.
    harmonic = _harmonic_basis(problems, count) if 0 < count <= MAX_HARMONIC_FORMS else np.zeros((len(x), 0))
    harmonic_matrix = harmonic.T @ np.column_stack([A(h) for h in harmonic.T] or [np.zeros((len(x), 0))])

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
            out = r / diagonal + gradient_part(r)
            if harmonic.shape[1]:
                out += harmonic @ np.linalg.solve(harmonic_matrix, harmonic.T @ r)
            return out + curl.result()

        return _flexible_cg(A, rhs, x, precondition)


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
    _warn_unconverged(MAX_CG_ITERATIONS)
    return x, MAX_CG_ITERATIONS


def _harmonic_basis(problems: ScalarProblems, count: int) -> np.ndarray:
    """(e, count) orthonormal harmonic 1-forms: random 1-forms without their coexact and exact parts.

    Removing ``D d1ᵀ β`` (``K β = d1 ω``) leaves ``d1 h = 0`` whatever D is, and then removing
    ``d0 α`` (``L α = d0ᵀ ⋆1 h``) leaves ``d0ᵀ ⋆1 h = 0`` too: exactly M's kernel (to the solves'
    tolerance).
    """
    forms = np.random.default_rng(0).standard_normal((problems.d0.shape[0], count))
    for k in range(count):
        h = forms[:, k]
        h -= problems.inverse_star1 * (problems.d1.T @ problems.solve_triangle(problems.d1 @ h, CG_RTOL))
        h -= problems.d0 @ problems.solve_vertex(problems.d0.T @ (problems.star1 * h), CG_RTOL)
    return np.linalg.qr(forms)[0]


def _warn_unconverged(info: int) -> None:
    """CG's result is finite even when it stops early; say so rather than pass it on silently."""
    if info > 0:
        logging.getLogger("usd_hairfield").warning(
            "the field solve stopped after %d conjugate-gradient iterations short of its tolerance; "
            "the hair directions are approximate", info)


def harmonic_form_count(mesh: TriMesh) -> int:
    """How many independent harmonic 1-forms the mesh carries, from each piece's Euler characteristic.

    A closed piece has 2g of them (χ = V − E + F = 2 − 2g), a piece with b boundary loops 2g + b − 1
    (χ = 2 − 2g − b): only spheres (χ = 2) and discs (χ = 1) have none.
    """
    component = mesh.vertex_component
    k = mesh.n_components
    used = np.zeros(mesh.n_points, dtype=bool)
    used[mesh.triangles] = True
    vertices = np.bincount(component[used], minlength=k)
    edges = np.bincount(component[mesh.edges[:, 0]], minlength=k)
    faces = np.bincount(component[mesh.triangles[:, 0]], minlength=k)
    chi = vertices - edges + faces
    uses = np.bincount(mesh.tri_edges.ravel(), minlength=mesh.n_edges)
    bounded = np.bincount(component[mesh.edges[uses == 1, 0]], minlength=k) > 0
    count = np.where(bounded, 1 - chi, 2 - chi)
    return int(np.clip(count[faces > 0], 0, None).sum())



def solve_one_form(mesh: TriMesh, constraints: FieldConstraints, *, method: str = "auto"
                   ) -> tuple[np.ndarray, tuple[int, ...]]:
    """Solve Equation 1 for the 1-form of the field.

    Parameters
    ----------
    mesh : the triangle mesh (scene units).
    constraints : vertex (n,), triangle (m,), edge_value / edge_weight (e,), see the module docstring.
    method : ``"auto"`` (without edge constraints: on spheres and discs the dense split up to
        ``DENSE_MAX_UNKNOWNS`` unknowns per scalar problem, the split above ``SPLIT_MIN_EDGES``
        edges; elsewhere direct up to ``DIRECT_MAX_EDGES`` edges, else split; with edge
        constraints direct up to ``DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS``, else CG),
        ``"direct"``, ``"split"``, ``"cg"`` or ``"dense"``.

    Returns
    -------
    one_form : (e,) float64, the integral of the field along each edge (tail → head), finite;
        exactly 0 on unconstrained components.
    unconstrained : ids of the components with no constraint (the caller applies the fallback).
    """
    if method not in METHODS:
        raise ValueError(f"unknown field solve method {method!r}; expected one of {METHODS}")
    check_constraints(mesh, constraints)
    if method == "auto":
        harmonic = harmonic_form_count(mesh)
        if not constraints.has_edges and not harmonic:
            unknowns = max(mesh.n_points,
                           len(mesh.triangles) if split.needs_triangle_problem(mesh, constraints) else 0)
            method = ("dense" if unknowns <= DENSE_MAX_UNKNOWNS else
                      "split" if mesh.n_edges > SPLIT_MIN_EDGES else "direct")
        elif is_small(mesh) and harmonic <= MAX_HARMONIC_FORMS:
            method = "cg"                    # dense scalar solves: no scipy, the direct answer
        elif constraints.has_edges:
            method = "direct" if mesh.n_edges <= DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS else "cg"
        else:
            method = "direct" if mesh.n_edges <= DIRECT_MAX_EDGES else "split"
    solver = {"direct": solve_direct, "split": solve_split, "cg": solve_cg, "dense": solve_dense}[method]
    one_form = solver(mesh, constraints)
    unconstrained = unconstrained_components(mesh, constraints)
    edge_component = mesh.vertex_component[mesh.edges[:, 0]]
    one_form = np.where(np.isin(edge_component, unconstrained), 0.0, one_form)
    return one_form, unconstrained
