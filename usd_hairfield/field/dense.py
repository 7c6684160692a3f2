"""The small-mesh backend: the split's scalar problems as dense matrices, solved by LU.

A mesh whose scalar problems have at most a few thousand unknowns (``DENSE_MAX_UNKNOWNS`` in
:mod:`usd_hairfield.field.solve`, which tells when this backend is used) is solved here with numpy
alone: loading scipy would cost a small coat more than its whole solve. The only import of this
module is :func:`usd_hairfield.field.split.scalar_problems`.
"""

from __future__ import annotations

import numpy as np

from ..mesh import geometry
from ..mesh.topology import TriMesh
from . import dec
from .split import (ScalarProblems, clamped_inverse_star1, shared_edges, triangle_groups,
                    vertex_groups)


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
    d1 = dec.d1_incidence(mesh, valid)
    if with_triangles:
        m = int(valid.sum())
        edge, triangle, sign = d1.cols, d1.rows, d1.signs
        K = np.zeros((m, m))
        np.add.at(K.ravel(), triangle * m + triangle, D[edge])
        first, second = shared_edges(edge)
        weight = sign[first] * sign[second] * D[edge[first]]
        np.add.at(K.ravel(), triangle[first] * m + triangle[second], weight)
        np.add.at(K.ravel(), triangle[second] * m + triangle[first], weight)
        triangle_groups_, open_group = triangle_groups(mesh, valid)
        ground = np.unique(triangle_groups_, return_index=True)[1][~open_group]
        solve_triangle = _grounded_lu(K, ground)
    solve_vertex = _grounded_lu(L, np.unique(groups, return_index=True)[1])
    return ScalarProblems(dec.d0_incidence(mesh), star0, star1, groups, solve_vertex, d1, valid, areas[valid], D,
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
