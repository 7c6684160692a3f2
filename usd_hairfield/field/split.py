"""The split of Equation 1 into two scalar problems, and its dense solver for small meshes.

Without edge constraints the 1-form is ``c = c₁ + d0 α`` with ``c₁ = D d1ᵀ γ``, ``K γ = r`` and
``L α = vertex − d0ᵀ ⋆1 c₁`` (``L = d0ᵀ ⋆1 d0``, ``K = d1 D d1ᵀ``, D the positive clamp of ⋆1⁻¹; see
:mod:`usd_hairfield.field.solve`). :func:`split_one_form` does that with any pair of scalar solvers:
the multigrid CG of ``solve.py`` for large meshes, or the dense LU of :func:`dense_problems` for
small ones — which needs neither scipy nor its 0.2 s of import, most of a small coat's start-up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh import geometry
from ..mesh.topology import TriMesh, connected_components
from . import dec
from .constraints import FieldConstraints

#: The positive clamp of ⋆1 in the split's particular solution, relative to the mean |⋆1|.
STAR1_FLOOR = 0.05
#: Relative residual of the scalar solves.
CG_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class ScalarProblems:
    """The split's two scalar problems on one mesh, with their solvers.

    The vertex problem is the cotangent Laplacian ``L = d0ᵀ ⋆1 d0``; the triangle problem is
    ``K = d1 D d1ᵀ`` on the valid triangles. ``d0`` and ``d1`` are anything that multiplies a vector
    (``@``) and has a transpose (``.T``): scipy matrices or :class:`Incidence`.
    """

    d0: object
    star0: np.ndarray
    star1: np.ndarray
    vertex_groups: np.ndarray            # (n,) connected group of every point in L's graph
    solve_vertex: object                 # solve(rhs, rtol) for L
    d1: object                           # rows of the valid triangles only
    valid: np.ndarray                    # (m,) bool
    areas: np.ndarray                    # (m_valid,) areas of the valid triangles
    inverse_star1: np.ndarray            # (e,) D
    triangle_groups: np.ndarray          # (m_valid,) connected group of every valid triangle in K's graph
    open_group: np.ndarray               # (groups,) bool, the group has a boundary (K is definite there)
    solve_triangle: object               # solve(rhs, rtol) for K, None when no triangle problem is built


@dataclass(frozen=True)
class Incidence:
    """A signed incidence matrix (``shape``, entries ``signs`` at ``(rows, cols)``) applied with numpy."""

    rows: np.ndarray
    cols: np.ndarray
    signs: np.ndarray
    shape: tuple[int, int]
    transposed: bool = False

    @property
    def T(self) -> "Incidence":
        return Incidence(self.rows, self.cols, self.signs, self.shape, not self.transposed)

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        into, out_of, size = ((self.cols, self.rows, self.shape[1]) if self.transposed
                              else (self.rows, self.cols, self.shape[0]))
        return np.bincount(into, weights=self.signs * x[out_of], minlength=size)


def d0_incidence(mesh: TriMesh) -> Incidence:
    """``dec.d0`` as an :class:`Incidence`."""
    e = mesh.n_edges
    return Incidence(np.repeat(np.arange(e), 2), mesh.edges.ravel(), np.tile([-1.0, 1.0], e),
                     (e, mesh.n_points))


def d1_incidence(mesh: TriMesh, valid: np.ndarray | None = None) -> Incidence:
    """``dec.d1`` as an :class:`Incidence`, restricted to the ``valid`` triangles' rows when given."""
    valid = np.ones(len(mesh.triangles), dtype=bool) if valid is None else valid
    rows = np.repeat(np.arange(int(valid.sum())), 3)
    return Incidence(rows, mesh.tri_edges[valid].ravel(), mesh.tri_edge_sign[valid].ravel().astype(np.float64),
                     (int(valid.sum()), mesh.n_edges))


def clamped_inverse_star1(star1: np.ndarray) -> np.ndarray:
    """D: ``1 / max(⋆1, STAR1_FLOOR · mean |⋆1|)``, positive everywhere."""
    floor = STAR1_FLOOR * max(np.abs(star1).mean(), np.finfo(np.float64).tiny)
    return 1.0 / np.maximum(star1, floor)


def vertex_groups(mesh: TriMesh, star1: np.ndarray) -> np.ndarray:
    """(n,) the connected groups of L's graph: points joined by edges of non-zero cot weight."""
    joined = star1 != 0
    return connected_components(mesh.n_points, mesh.edges[joined, 0], mesh.edges[joined, 1])[1]


def triangle_groups(mesh: TriMesh, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """K's graph on the valid triangles: ``(groups (m_valid,), open_group (groups,) bool)``.

    Valid triangles sharing an edge are joined; a group with an edge used by one of them only has
    a boundary.
    """
    edge = mesh.tri_edges[valid].ravel()
    first, second = _shared_edges(edge)
    count, groups = connected_components(int(valid.sum()), first // 3, second // 3)
    uses = np.bincount(edge, minlength=mesh.n_edges)
    open_group = np.zeros(count, dtype=bool)
    open_group[groups[(uses[mesh.tri_edges[valid]] == 1).any(axis=1)]] = True
    return groups, open_group


def _shared_edges(edge: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For the edges two triangle sides share, the two sides: positions in ``edge`` (the edge of each
    side, 3 per triangle), which holds an edge at most twice (``build_trimesh`` refuses more)."""
    order = np.argsort(edge, kind="stable")
    pair = np.flatnonzero(edge[order][1:] == edge[order][:-1])
    return order[pair], order[pair + 1]


def remove_group_means(values: np.ndarray, groups: np.ndarray, weights: np.ndarray,
                       keep: np.ndarray | None = None) -> np.ndarray:
    """``values`` minus their ``weights``-weighted mean over each group (not over groups in ``keep``)."""
    n = int(groups.max(initial=-1)) + 1
    mean = np.bincount(groups, weights=weights * values, minlength=n) / np.bincount(groups, weights=weights,
                                                                                   minlength=n)
    if keep is not None:
        mean[keep] = 0.0
    return values - mean[groups]


def split_one_form(mesh: TriMesh, constraints: FieldConstraints, problems: ScalarProblems,
                   rtol: float = CG_RTOL) -> np.ndarray:
    """(e,) the 1-form of the vertex and triangle constraints (edge constraints are ignored)."""
    c1 = np.zeros(mesh.n_edges)
    triangle = np.where(problems.valid, constraints.triangle, 0.0)[problems.valid]
    if np.any(triangle != 0):
        # A closed group cannot hold a net circulation: remove its area-weighted mean (as Eq. 1 does).
        density = remove_group_means(triangle / problems.areas, problems.triangle_groups, problems.areas,
                                     keep=problems.open_group)
        gamma = problems.solve_triangle(density * problems.areas, rtol)
        c1 = problems.inverse_star1 * (problems.d1.T @ gamma)
    vertex = np.asarray(constraints.vertex, dtype=np.float64)
    rhs = (remove_group_means(vertex / problems.star0, problems.vertex_groups, problems.star0) * problems.star0
           - problems.d0.T @ (problems.star1 * c1))
    return c1 + problems.d0 @ problems.solve_vertex(rhs, rtol)


def needs_triangle_problem(mesh: TriMesh, constraints: FieldConstraints) -> bool:
    """Whether some valid triangle carries a circulation (else the triangle problem is not built)."""
    return bool(np.any(np.asarray(constraints.triangle)[geometry.valid_triangles(mesh)] != 0))


def dense_problems(mesh: TriMesh, with_triangles: bool) -> ScalarProblems:
    """The scalar problems as dense matrices, solved by LU (for a few thousand unknowns at most)."""
    areas = geometry.triangle_areas(mesh)
    valid = geometry.valid_triangles(mesh, areas)
    star0, star1 = dec.star0(mesh, areas), dec.star1(mesh, valid)
    n = mesh.n_points
    tail, head = mesh.edges[:, 0], mesh.edges[:, 1]
    L = np.zeros((n, n))
    for i, j, sign in ((tail, tail, 1.0), (head, head, 1.0), (tail, head, -1.0), (head, tail, -1.0)):
        np.add.at(L.ravel(), i * n + j, sign * star1)
    groups = vertex_groups(mesh, star1)
    D = clamped_inverse_star1(star1)
    triangle_groups_, open_group, solve_triangle = np.zeros(0, np.int64), np.zeros(0, bool), None
    d1 = d1_incidence(mesh, valid)
    if with_triangles:
        m = int(valid.sum())
        edge, triangle, sign = d1.cols, d1.rows, d1.signs
        K = np.zeros((m, m))
        np.add.at(K.ravel(), triangle * m + triangle, D[edge])
        first, second = _shared_edges(edge)
        weight = sign[first] * sign[second] * D[edge[first]]
        np.add.at(K.ravel(), triangle[first] * m + triangle[second], weight)
        np.add.at(K.ravel(), triangle[second] * m + triangle[first], weight)
        triangle_groups_, open_group = triangle_groups(mesh, valid)
        ground = np.unique(triangle_groups_, return_index=True)[1][~open_group]
        solve_triangle = _grounded_lu(K, ground)
    solve_vertex = _grounded_lu(L, np.unique(groups, return_index=True)[1])
    return ScalarProblems(d0_incidence(mesh), star0, star1, groups, solve_vertex, d1, valid, areas[valid], D,
                          triangle_groups_, open_group, solve_triangle)


def _grounded_lu(A: np.ndarray, ground: np.ndarray) -> "_DenseSolver":
    """A solver for a dense PSD ``A`` whose kernel is the constants on groups: one unknown of each
    group (``ground``) gets the mean |diagonal| added (in place), as the sparse solver does."""
    A[ground, ground] += max(np.abs(np.diag(A)).mean(), np.finfo(np.float64).tiny)
    return _DenseSolver(A)


class _DenseSolver:
    """``solver(rhs, rtol)``: an LU solve the first time; from the second on (the edge CG's
    preconditioner solves four times per iteration) the kept inverse, so a solve is one product."""

    def __init__(self, A: np.ndarray):
        self._A, self._inverse, self._solves = A, None, 0

    def __call__(self, rhs: np.ndarray, rtol: float) -> np.ndarray:
        self._solves += 1
        if self._inverse is None and self._solves > 1:
            self._inverse = np.linalg.inv(self._A)
        return np.linalg.solve(self._A, rhs) if self._inverse is None else self._inverse @ rhs
