"""The split of Equation 1 into two scalar problems, and those problems on a mesh.

Without edge constraints the 1-form is ``c = c₁ + d0 α`` with ``c₁ = D d1ᵀ γ``, ``K γ = r`` and
``L α = vertex − d0ᵀ ⋆1 c₁`` (``L = d0ᵀ ⋆1 d0``, ``K = d1 D d1ᵀ``, D the positive clamp of ⋆1⁻¹; see
:mod:`usd_hairfield.field.solve`). :func:`split_one_form` does that with either backend of
:func:`scalar_problems`: sparse matrices with the multigrid CG of ``multigrid.py``, or the dense LU
of ``dense.py`` for small meshes, which loads no scipy.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..mesh import geometry
from ..mesh.topology import TriMesh, connected_components
from . import dec
from .constraints import FieldConstraints
from .multigrid import GroundedSolver

#: The positive clamp of ⋆1 in the split's particular solution, relative to the mean |⋆1|.
STAR1_FLOOR = 0.05
#: Relative residual of the scalar solves.
CG_RTOL = 1e-9
#: Threads of the sparse problems' set-up and of the edge CG's preconditioner (vertex and triangle
#: problems side by side).
SOLVE_THREADS = min(2, os.cpu_count() or 1)


@dataclass(frozen=True, eq=False)
class ScalarProblems:
    """The split's two scalar problems on one mesh, with their solvers.

    The vertex problem is the cotangent Laplacian ``L = d0ᵀ ⋆1 d0``; the triangle problem is
    ``K = d1 D d1ᵀ`` on the valid triangles. ``d0`` and ``d1`` are anything that multiplies a vector
    (``@``) and has a transpose (``.T``): scipy matrices or :class:`~usd_hairfield.field.dec.Incidence`.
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


def clamped_inverse_star1(star1: np.ndarray) -> np.ndarray:
    """D: ``1 / max(⋆1, STAR1_FLOOR · mean |⋆1|)``, positive everywhere."""
    floor = STAR1_FLOOR * max(np.abs(star1).mean(), np.finfo(np.float64).tiny)
    return 1.0 / np.maximum(star1, floor)


def unclamped(star1: np.ndarray, inverse_star1: np.ndarray) -> bool:
    """Whether D (``inverse_star1``, :func:`clamped_inverse_star1`) is ⋆1⁻¹ itself: no cot weight
    lies under the clamp."""
    return bool(np.all(star1 * inverse_star1 > 1.0 - 1e-9))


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
    first, second = shared_edges(edge)
    count, groups = connected_components(int(valid.sum()), first // 3, second // 3)
    uses = np.bincount(edge, minlength=mesh.n_edges)
    open_group = np.zeros(count, dtype=bool)
    open_group[groups[(uses[mesh.tri_edges[valid]] == 1).any(axis=1)]] = True
    return groups, open_group


def shared_edges(edge: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def scalar_problems(mesh: TriMesh, with_triangles: bool, dense: bool) -> ScalarProblems:
    """The split's scalar problems (the triangle problem only ``with_triangles``): ``dense`` the
    small-mesh backend (:mod:`usd_hairfield.field.dense`, numpy only), else :func:`sparse_problems`.
    Which one a mesh takes is decided in :mod:`usd_hairfield.field.solve`."""
    if dense:
        from .dense import dense_problems   # the only import of the small-mesh backend

        return dense_problems(mesh, with_triangles)
    return sparse_problems(mesh, with_triangles)


def sparse_problems(mesh: TriMesh, with_triangles: bool) -> ScalarProblems:
    """The split's scalar problems as sparse matrices with multigrid CG solvers."""
    from scipy import sparse

    areas = geometry.triangle_areas(mesh)
    valid = geometry.valid_triangles(mesh, areas)
    star0, star1 = dec.star0(mesh, areas), dec.star1(mesh, valid)
    D0 = dec.d0(mesh)
    spacing = float(np.linalg.norm(D0 @ mesh.points, axis=1).mean())      # mean edge length
    D1 = dec.d1(mesh)[np.flatnonzero(valid)]
    D = clamped_inverse_star1(star1)

    def triangle_problem():
        K = (D1 @ sparse.diags(D) @ D1.T).tocsr()
        groups, open_group = triangle_groups(mesh, valid)
        first = np.unique(groups, return_index=True)[1]
        centroids = sum(geometry.triangle_corners(mesh))[valid] / 3.0
        # Neighbouring centroids lie about 1/√3 of an edge apart.
        return groups, open_group, GroundedSolver(K, first[~open_group], centroids, 0.6 * spacing)

    with ThreadPoolExecutor(SOLVE_THREADS) as threads:
        # The two hierarchies are built side by side (the sparse products release the GIL).
        triangles = threads.submit(triangle_problem) if with_triangles else None
        points_group = vertex_groups(mesh, star1)
        solve_vertex = GroundedSolver(dec.cotangent_laplacian(mesh, star1),
                                       np.unique(points_group, return_index=True)[1], mesh.points, spacing)
        triangles_group, open_group, solve_triangle = (
            triangles.result() if triangles else (np.zeros(0, np.int64), np.zeros(0, bool), None))
    return ScalarProblems(D0, star0, star1, points_group, solve_vertex, D1, valid, areas[valid], D,
                          triangles_group, open_group, solve_triangle)
