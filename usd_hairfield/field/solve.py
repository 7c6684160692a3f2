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
``"cg"``      Conjugate gradients on Equation 1 (Jacobi preconditioner) started from the split solution
    of the vertex and triangle constraints, so only the edges' pull has to be iterated.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy import sparse
from scipy.linalg import lu_factor, lu_solve
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import LinearOperator, cg, splu

from ..errors import ConstraintError
from ..mesh import geometry
from ..mesh.topology import TriMesh
from . import dec
from .constraints import FieldConstraints

#: Diagonal shift of M, relative to its mean diagonal, that removes the harmonic null space.
REGULARISATION = 1e-10
#: Without edge constraints, meshes with harmonic 1-forms (genus > 0, several boundary loops) are
#: solved directly up to this many edges (0.8 s at 30k edges on 2 cores; the split takes 0.7 s at
#: 123k edges where the direct solve takes 7.5 s). Spheres and discs take the split at any size
#: above :data:`SPLIT_MIN_EDGES`: there it equals the direct solve exactly.
DIRECT_MAX_EDGES = 40_000
SPLIT_MIN_EDGES = 5_000
#: With edge constraints the direct solve is used up to this size; beyond it Jacobi CG started from
#: the split solution is faster (2 cores, icospheres with a source and a line of edges: 30k edges
#: direct 0.82 s, CG 0.42 s; 123k edges direct 8.4 s, CG 1.7 s; 491k edges CG 16 s).
DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS = 10_000
#: Multigrid levels stop coarsening at this many unknowns (solved densely).
COARSE_SIZE = 1500
#: Jacobi sweeps before and after each coarse correction.
SMOOTHING_SWEEPS = 2
MAX_CG_ITERATIONS = 2000
#: Relative residual at which the iterative solves stop.
CG_RTOL = 1e-9
#: ... and the CG of Equation 1 with edge constraints: against the direct solve at 123k edges the
#: directions differ by 0.001° (median) and 0.07° (max) at 1e-7, 0.0° at 1e-9 for 1.4× the time.
EDGE_CG_RTOL = 1e-7
#: The positive clamp of ⋆1 in the split's particular solution, relative to the mean |⋆1|.
STAR1_FLOOR = 0.05

METHODS = ("auto", "direct", "split", "cg")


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
    areas = geometry.triangle_areas(mesh)
    star0, star1, star2 = dec.star0(mesh, areas), dec.star1(mesh), dec.star2(mesh, areas)
    weight, target = edge_penalty(mesh, constraints)
    M = dec.hodge_laplacian1(mesh)
    shift = REGULARISATION * max(M.diagonal().mean(), np.finfo(np.float64).tiny)
    A = (M + sparse.diags(weight + shift)).tocsr()
    rhs = (star1 * (dec.d0(mesh) @ (constraints.vertex / star0))
           + dec.d1(mesh).T @ (star2 * constraints.triangle) + weight * target)
    return A, rhs


def solve_direct(mesh: TriMesh, constraints: FieldConstraints) -> np.ndarray:
    """(e,) the 1-form from a sparse LU of Equation 1: the reference solution."""
    A, rhs = equation1(mesh, constraints)
    return splu(A.tocsc(), permc_spec="COLAMD").solve(rhs)


def _grounded_solve(A: sparse.csr_matrix, rhs: np.ndarray, ground: np.ndarray, points: np.ndarray,
                    spacing: float) -> np.ndarray:
    """Solve a PSD system whose kernel is the constants on some groups of unknowns.

    ``ground`` holds one unknown of each such group (its rhs must sum to 0 over the group). Adding to
    their diagonal makes the matrix definite without changing the solution up to a constant per group:
    the group's rows sum to zero, so the grounded unknown ends up 0. ``points`` (k, 3) and ``spacing``
    (scene units) place the unknowns for the multigrid preconditioner.
    """
    scale = max(np.abs(A.diagonal()).mean(), np.finfo(np.float64).tiny)
    shift = np.zeros(A.shape[0])
    shift[ground] = scale
    A = (A + sparse.diags(shift)).tocsr()
    precondition = _multigrid(A, points, spacing)
    x, info = cg(A, rhs, rtol=CG_RTOL, maxiter=MAX_CG_ITERATIONS,
                 M=LinearOperator(A.shape, matvec=precondition, dtype=np.float64))
    _warn_unconverged(info)
    return x


def _multigrid(A: sparse.csr_matrix, points: np.ndarray, spacing: float):
    """A symmetric smoothed-aggregation V-cycle for ``A`` (a function rhs → approximate solution).

    Aggregates are the unknowns falling in one cube of a grid three spacings wide (coarser levels
    triple it), so the hierarchy is built with a handful of vectorised sparse products; SuperLU is no
    option at this size (over 10 min for the 164k-point cot Laplacian with MMD_AT_PLUS_A).
    """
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


def _graph_groups(A: sparse.csr_matrix) -> tuple[np.ndarray, int]:
    """Connected components of the graph of a matrix's non-zero off-diagonal entries."""
    off = A - sparse.diags(A.diagonal())
    off.eliminate_zeros()
    n_groups, groups = connected_components(off, directed=False)
    return groups, n_groups


def solve_split(mesh: TriMesh, constraints: FieldConstraints) -> np.ndarray:
    """(e,) the 1-form of vertex and triangle constraints from two scalar Poisson solves.

    Edge constraints are ignored here (``solve_cg`` adds them); see the module docstring.
    """
    areas = geometry.triangle_areas(mesh)
    valid = geometry.valid_triangles(mesh, areas)
    star0, star1 = dec.star0(mesh, areas), dec.star1(mesh, valid)
    D0 = dec.d0(mesh)
    c1 = np.zeros(mesh.n_edges)
    spacing = float(np.linalg.norm(D0 @ mesh.points, axis=1).mean())      # mean edge length

    triangle = np.where(valid, constraints.triangle, 0.0)
    if np.any(triangle != 0):
        D1 = dec.d1(mesh)[np.flatnonzero(valid)]
        floor = STAR1_FLOOR * max(np.abs(star1).mean(), np.finfo(np.float64).tiny)
        D = 1.0 / np.maximum(star1, floor)
        K = (D1 @ sparse.diags(D) @ D1.T).tocsr()
        groups, n_groups = _graph_groups(K)
        # A closed group cannot hold a net circulation: remove its area-weighted mean (as Eq. 1 does).
        uses = np.bincount(mesh.tri_edges[valid].ravel(), minlength=mesh.n_edges)
        open_group = np.zeros(n_groups, dtype=bool)
        open_group[groups[(uses[mesh.tri_edges[valid]] == 1).any(axis=1)]] = True
        a = areas[valid]
        r = triangle[valid]
        mean = np.bincount(groups, weights=r, minlength=n_groups) / np.bincount(groups, weights=a,
                                                                                minlength=n_groups)
        r = r - np.where(open_group, 0.0, mean)[groups] * a
        first = np.unique(groups, return_index=True)[1]
        centroids = mesh.points[mesh.triangles[valid]].mean(axis=1)
        gamma = _grounded_solve(K, r, first[~open_group], centroids, 0.6 * spacing)
        c1 = D * (D1.T @ gamma)

    L = dec.cotangent_laplacian(mesh, star1)
    groups, n_groups = _graph_groups(L)
    vertex = np.asarray(constraints.vertex, dtype=np.float64)
    mean = np.bincount(groups, weights=vertex, minlength=n_groups) / np.bincount(groups, weights=star0,
                                                                                 minlength=n_groups)
    rhs = vertex - mean[groups] * star0 - D0.T @ (star1 * c1)
    ground = np.unique(groups, return_index=True)[1]
    return c1 + D0 @ _grounded_solve(L, rhs, ground, mesh.points, spacing)


def solve_cg(mesh: TriMesh, constraints: FieldConstraints) -> np.ndarray:
    """(e,) Equation 1 by Jacobi-preconditioned CG, started from :func:`solve_split`."""
    A, rhs = equation1(mesh, constraints)
    diagonal = A.diagonal()
    jacobi = LinearOperator(A.shape, matvec=lambda x: x / diagonal, dtype=np.float64)
    x, info = cg(A, rhs, x0=solve_split(mesh, constraints), rtol=EDGE_CG_RTOL,
                 maxiter=MAX_CG_ITERATIONS, M=jacobi)
    _warn_unconverged(info)
    return x


def _warn_unconverged(info: int) -> None:
    """CG's result is finite even when it stops early; say so rather than pass it on silently."""
    if info > 0:
        logging.getLogger("usd_hairfield").warning(
            "the field solve stopped after %d conjugate-gradient iterations short of its tolerance; "
            "the hair directions are approximate", info)


def has_harmonic_forms(mesh: TriMesh) -> bool:
    """Whether some connected piece carries harmonic 1-forms (Euler characteristic V − E + F < 1).

    A closed piece has 2g of them (χ = 2 − 2g), a piece with b boundary loops 2g + b − 1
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
    return bool(np.any(chi[faces > 0] < 1))


def solve_one_form(mesh: TriMesh, constraints: FieldConstraints, *, method: str = "auto"
                   ) -> tuple[np.ndarray, tuple[int, ...]]:
    """Solve Equation 1 for the 1-form of the field.

    Parameters
    ----------
    mesh : the triangle mesh (scene units).
    constraints : vertex (n,), triangle (m,), edge_value / edge_weight (e,), see the module docstring.
    method : ``"auto"`` (without edge constraints: the split on spheres and discs above
        ``SPLIT_MIN_EDGES`` edges, elsewhere direct up to ``DIRECT_MAX_EDGES`` edges, else split;
        with edge constraints direct up to ``DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS``, else CG),
        ``"direct"``, ``"split"``
        or ``"cg"``.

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
        if constraints.has_edges:
            method = "direct" if mesh.n_edges <= DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS else "cg"
        else:
            exact_split = mesh.n_edges > SPLIT_MIN_EDGES and not has_harmonic_forms(mesh)
            method = "direct" if mesh.n_edges <= DIRECT_MAX_EDGES and not exact_split else "split"
    solver = {"direct": solve_direct, "split": solve_split, "cg": solve_cg}[method]
    one_form = solver(mesh, constraints)
    unconstrained = unconstrained_components(mesh, constraints)
    edge_component = mesh.vertex_component[mesh.edges[:, 0]]
    one_form = np.where(np.isin(edge_component, unconstrained), 0.0, one_form)
    return one_form, unconstrained
