"""The field stage's solve: which method solves Equation 1 on a mesh, and the entry point.

Equation 1 and the units of the constraints: :mod:`usd_hairfield.field.equation1`. This is the one
place that says which method solves it (``solve_one_form(..., method="auto")`` follows
:func:`choose_method`); the other modules refer here.

Methods
-------
``"direct"``  SuperLU of the regularised Equation 1 (``equation1.py``). The reference; for meshes up to
    some ten thousand edges, where no faster method gives its answer (thresholds below).
``"split"``   Without edge constraints Equation 1 decouples into two scalar problems (no inverse of ⋆1
    anywhere, so zero/negative cot weights are fine): a particular solution ``c₁ = D d1ᵀ γ`` of
    ``d1 c₁ = r`` with ``(d1 D d1ᵀ) γ = r`` and any positive diagonal D (⋆1⁻¹ clamped: exact when every
    weight is positive), then ``c = c₁ + d0 α`` with ``L α = vertex − d0ᵀ ⋆1 c₁`` (``split.py``). This
    satisfies both equations of the Hodge decomposition exactly, so it equals the direct solve on
    genus-0 surfaces (on genus > 0 its harmonic part is ⋆1-orthogonal rather than
    Euclidean-orthogonal to the harmonic forms, a small difference). The scalar problems use CG with
    a smoothed-aggregation multigrid preconditioner (``multigrid.py``).
``"dense"``   The split with dense LU solves of its two scalar problems: the small-mesh backend
    (``dense.py``), numpy only. Spheres and discs without edge constraints and at most
    ``DENSE_MAX_UNKNOWNS`` unknowns, where it equals the direct solve.
``"cg"``      Flexible conjugate gradients on Equation 1 (``edge_cg.py``), whose iteration count does not
    grow with the resolution. On spheres and discs of well-shaped triangles (every cot weight above
    the split's clamp: ``edge_cg.well_shaped``) it is preconditioned by piecewise-linear vector
    fields (one V-cycle of the vertex Laplacian per ambient component, and Jacobi) and started from
    the split of the vertex constraints: no triangle problem is built. Elsewhere (harmonic forms,
    ``harmonic.py``, or clamped cot weights) it is started from the split solution of the vertex
    and triangle constraints and preconditioned by M's inverse in the split's terms; on small meshes
    (:func:`is_small`) its scalar solves are the dense backend's, so a small mesh with edge
    constraints or harmonic forms gets the direct answer without scipy.

``"auto"`` (:func:`choose_method`): without edge constraints on spheres and discs (no harmonic form),
the dense split up to ``DENSE_MAX_UNKNOWNS`` unknowns per scalar problem, the sparse split above
``SPLIT_MIN_EDGES`` edges, direct between; on small meshes with edge constraints or at most
``MAX_HARMONIC_FORMS`` harmonic forms, the dense CG; otherwise with edge constraints direct up to
``DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS`` edges, else CG; without them direct up to
``DIRECT_MAX_EDGES`` edges, else split. The thresholds come from ``benchmarks/bench_solver.py``.
"""

from __future__ import annotations

import numpy as np

from ..mesh.topology import TriMesh
from . import equation1, split
from .constraints import FieldConstraints, check_constraints, unconstrained_components
from .edge_cg import MAX_HARMONIC_FORMS, edge_cg
from .harmonic import harmonic_form_count
from .interpolate import TangentField, interpolate_field

#: Without edge constraints, meshes with harmonic 1-forms (genus > 0, several boundary loops) are
#: solved directly up to this many edges, where the LU's fill-in still costs less than the split's
#: set-up; beyond it the split is much faster (its harmonic part differs slightly, see above).
DIRECT_MAX_EDGES = 40_000
#: Spheres and discs too large for the dense split take the sparse split above this many edges,
#: the direct solve below (equal answers; the direct one costs less there than two multigrid set-ups).
SPLIT_MIN_EDGES = 5_000
#: With edge constraints the direct solve is used up to this size; beyond it the edge CG is faster.
DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS = 10_000
#: Scalar problems of at most this many unknowns are solved densely (the small-mesh backend): an LU
#: of 2000 unknowns costs less than loading scipy, and its n² memory stays small (32 MB a matrix).
DENSE_MAX_UNKNOWNS = 2000

METHODS = ("auto", "direct", "split", "cg", "dense")


def is_small(mesh: TriMesh) -> bool:
    """Whether both scalar problems have at most ``DENSE_MAX_UNKNOWNS`` unknowns (dense solves)."""
    return max(mesh.n_points, len(mesh.triangles)) <= DENSE_MAX_UNKNOWNS


def choose_method(mesh: TriMesh, constraints: FieldConstraints) -> str:
    """The method ``"auto"`` takes for these constraints on this mesh (see the module docstring)."""
    harmonic = harmonic_form_count(mesh)
    if not constraints.has_edges and not harmonic:
        unknowns = max(mesh.n_points,
                       len(mesh.triangles) if split.needs_triangle_problem(mesh, constraints) else 0)
        return ("dense" if unknowns <= DENSE_MAX_UNKNOWNS else
                "split" if mesh.n_edges > SPLIT_MIN_EDGES else "direct")
    if is_small(mesh) and harmonic <= MAX_HARMONIC_FORMS:
        return "cg"                          # dense scalar solves: no scipy, the direct answer
    if constraints.has_edges:
        return "direct" if mesh.n_edges <= DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS else "cg"
    return "direct" if mesh.n_edges <= DIRECT_MAX_EDGES else "split"


def _split(mesh: TriMesh, constraints: FieldConstraints, dense: bool) -> np.ndarray:
    """(e,) the split's 1-form (edge constraints are ignored), with the dense or sparse backend."""
    problems = split.scalar_problems(mesh, split.needs_triangle_problem(mesh, constraints), dense)
    return split.split_one_form(mesh, constraints, problems)


_SOLVERS = {
    "direct": equation1.solve_direct,
    "split": lambda mesh, constraints: _split(mesh, constraints, dense=False),
    "dense": lambda mesh, constraints: _split(mesh, constraints, dense=True),
    "cg": lambda mesh, constraints: edge_cg(mesh, constraints, dense=is_small(mesh))[0],
}


def solve_one_form(mesh: TriMesh, constraints: FieldConstraints, *, method: str = "auto"
                   ) -> tuple[np.ndarray, tuple[int, ...]]:
    """Solve Equation 1 for the 1-form of the field.

    Parameters
    ----------
    mesh : the triangle mesh (scene units).
    constraints : vertex (n,), triangle (m,), edge_value / edge_weight (e,), in the units of
        :mod:`usd_hairfield.field.equation1`.
    method : ``"auto"`` (:func:`choose_method`), ``"direct"``, ``"split"``, ``"cg"`` or ``"dense"``;
        see the module docstring.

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
        method = choose_method(mesh, constraints)
    from threadpoolctl import threadpool_limits

    # One BLAS thread: a threaded LU or dot product sums in an order that depends on the thread
    # count, and the same input must give the same bytes on any machine (SPEC §2.1, seed). The limit
    # holds only the BLAS libraries loaded when it is set: scipy's OpenBLAS (another library than
    # numpy's) is loaded first for the solvers that use scipy, else it ran on every core.
    if method in ("direct", "split") or (method == "cg" and not is_small(mesh)):
        import scipy.linalg  # noqa: F401
    with threadpool_limits(1, user_api="blas"):
        one_form = _SOLVERS[method](mesh, constraints)
    unconstrained = unconstrained_components(mesh, constraints)
    edge_component = mesh.vertex_component[mesh.edges[:, 0]]
    one_form = np.where(np.isin(edge_component, unconstrained), 0.0, one_form)
    return one_form, unconstrained


def solve_field(mesh: TriMesh, constraints: FieldConstraints, *, fallback=(0.0, -1.0, 0.0),
                method: str = "auto") -> TangentField:
    """Solve Equation 1 on ``mesh`` and prepare the field for sampling (the field stage's entry point).

    Parameters
    ----------
    mesh : the triangle mesh, scene units.
    constraints : the field constraints (units: :mod:`usd_hairfield.field.equation1`).
    fallback : (3,) direction used on unconstrained components and where the field vanishes,
        mesh space (the pipeline passes −upAxis).
    method : the solver, see :func:`solve_one_form`.
    """
    one_form, unconstrained = solve_one_form(mesh, constraints, method=method)
    return interpolate_field(mesh, one_form, unconstrained, fallback)
