"""Smoothed-aggregation multigrid and the grounded CG it preconditions (the large meshes' solver).

The split's scalar problems (``field/split.py``) and, through them, the edge CG are solved with it
when a mesh is too large for dense solves (:mod:`usd_hairfield.field.solve` tells which).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy import sparse

#: Multigrid levels stop coarsening at this many unknowns (solved densely).
COARSE_SIZE = 1500
#: Jacobi sweeps before and after each coarse correction.
SMOOTHING_SWEEPS = 2
MAX_CG_ITERATIONS = 2000
#: Solves this loose or looser run in single precision (the edge CG's inner solves, 1e-2): float32
#: halves the memory traffic of every sparse product, which is what a V-cycle costs.
SINGLE_PRECISION_RTOL = 1e-3


class GroundedSolver:
    """A solver for a PSD system whose kernel is the constants on some groups of unknowns.

    ``ground`` holds one unknown of each such group (a rhs must sum to 0 over the group). Adding to
    their diagonal makes the matrix definite without changing the solution up to a constant per group:
    the group's rows sum to zero, so the grounded unknown ends up 0. ``points`` (k, 3) and ``spacing``
    (scene units) place the unknowns for the multigrid preconditioner.

    ``solver(rhs, rtol) -> x``: CG preconditioned by a multigrid V-cycle, in single precision from
    ``SINGLE_PRECISION_RTOL`` up (the hierarchy's float32 copy is made on the first such solve);
    ``iterations`` is the CG's count of the last solve (what the tests hold to). ``v_cycle(rhs)``
    is one single-precision V-cycle alone (a preconditioner's fixed approximate inverse).
    """

    def __init__(self, A: sparse.csr_matrix, ground: np.ndarray, points: np.ndarray, spacing: float):
        from scipy import sparse
        from scipy.sparse.linalg import LinearOperator

        scale = max(np.abs(A.diagonal()).mean(), np.finfo(np.float64).tiny)
        shift = np.zeros(A.shape[0])
        shift[ground] = scale
        self.matrix = (A + sparse.diags(shift)).tocsr()
        self._hierarchy = _hierarchy(self.matrix, points, spacing)
        self._double = (self.matrix, LinearOperator(A.shape, matvec=_v_cycle(*self._hierarchy, np.float64),
                                                    dtype=np.float64))
        self._single = None
        self.iterations = 0

    def __call__(self, rhs: np.ndarray, rtol: float) -> np.ndarray:
        from scipy.sparse.linalg import cg

        if rtol < SINGLE_PRECISION_RTOL:
            (matrix, precondition), dtype = self._double, np.float64
        else:
            (matrix, precondition), dtype = self._single_precision(), np.float32
        count = [0]
        x, info = cg(matrix, np.asarray(rhs, dtype), rtol=rtol, maxiter=MAX_CG_ITERATIONS, M=precondition,
                     callback=lambda _: count.__setitem__(0, count[0] + 1))
        self.iterations = count[0]
        warn_unconverged(info)
        return x.astype(np.float64, copy=False)

    def v_cycle(self, rhs: np.ndarray) -> np.ndarray:
        """(k,) one single-precision V-cycle for ``rhs`` (k,): a fixed symmetric positive definite
        approximation of the grounded matrix's inverse, the same linear map at every call."""
        return self._single_precision()[1].matvec(np.asarray(rhs, np.float32)).astype(np.float64)

    def _single_precision(self) -> tuple:
        """``(matrix, V-cycle)`` in float32, made on first use."""
        from scipy.sparse.linalg import LinearOperator

        if self._single is None:
            self._single = (self.matrix.astype(np.float32), LinearOperator(
                self.matrix.shape, matvec=_v_cycle(*self._hierarchy, np.float32), dtype=np.float32))
        return self._single


def _hierarchy(A: sparse.csr_matrix, points: np.ndarray, spacing: float) -> tuple[list, tuple]:
    """The levels ``(A, P, R, smoother)`` and the coarsest LU of a smoothed-aggregation hierarchy.

    Aggregates are the connected pieces of ``A``'s graph inside one cube of a grid three spacings
    wide (coarser levels triple it), so the hierarchy is built with a handful of vectorised sparse
    products (a sparse LU of a large cotangent Laplacian fills in far too much). Cubes alone would
    merge unknowns that lie close in space but far apart on the surface — two shells 0.3 % apart, the
    two sides of a thin plate or of a folded sheet — into one coarse unknown, which cannot hold the
    different values the two sides need: CG then takes some twenty times the iterations (250 against
    14 for two 82k-point shells). Split by the graph, every aggregate is a patch of one surface.
    """
    from scipy import sparse
    from scipy.linalg import lu_factor

    levels = []
    cell = 3.0 * spacing
    while A.shape[0] > COARSE_SIZE:
        cube = np.floor((points - points.min(axis=0)) / cell).astype(np.int64)
        size = cube.max(axis=0) + 1
        cell_id = (cube[:, 0] * size[1] + cube[:, 1]) * size[2] + cube[:, 2]
        aggregate = _graph_split(A, cell_id)
        if size.prod() == 1 and aggregate.max() + 1 > 0.8 * A.shape[0]:
            # Many separate pieces (scattered triangles) that no cube can join: merge them by space,
            # as the coarsening must end somewhere.
            aggregate = np.unique(cell_id, return_inverse=True)[1]
        cell *= 3.0
        n_coarse = int(aggregate.max()) + 1
        # A level that removes under a fifth of the unknowns costs a level for little coarsening.
        if n_coarse > 0.8 * A.shape[0]:
            continue
        inv_diag = 1.0 / A.diagonal()
        # Smoothed aggregation's damping (Vaněk, Mandel & Brezina 1996): it minimises the largest
        # λ (1 − ωλ)² over D⁻¹A's spectrum [0, ρ]; the Jacobi sweeps use it too.
        omega = 4.0 / (3.0 * _spectral_radius(A, inv_diag))
        T = sparse.csr_matrix((np.ones(A.shape[0]), (np.arange(A.shape[0]), aggregate)),
                              shape=(A.shape[0], n_coarse))
        P = (T - omega * (sparse.diags(inv_diag) @ A @ T)).tocsr()
        levels.append((A, P, P.T.tocsr(), omega * inv_diag))
        counts = np.bincount(aggregate, minlength=n_coarse)[:, None]
        points = (T.T @ points) / counts
        A = (P.T @ A @ P).tocsr()
    return levels, lu_factor(A.toarray())


def _v_cycle(levels: list, coarse: tuple, dtype):
    """The symmetric V-cycle of a hierarchy in ``dtype`` (a function rhs → approximate solution)."""
    from scipy.linalg import lu_solve

    levels = [tuple(part.astype(dtype, copy=False) for part in level) for level in levels]

    def cycle(b: np.ndarray, level: int = 0) -> np.ndarray:
        if level == len(levels):
            return lu_solve(coarse, b).astype(dtype, copy=False)
        A, P, R, smoother = levels[level]
        x = smoother * b
        for _ in range(SMOOTHING_SWEEPS - 1):
            x += smoother * (b - A @ x)
        x += P @ cycle(R @ (b - A @ x), level + 1)
        for _ in range(SMOOTHING_SWEEPS):
            x += smoother * (b - A @ x)
        return x

    return cycle


def _graph_split(A: sparse.csr_matrix, cell: np.ndarray) -> np.ndarray:
    """(k,) aggregate ids: the connected pieces of ``A``'s graph inside each cell (``cell`` (k,) ids)."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    coo = A.tocoo()
    inside = cell[coo.row] == cell[coo.col]
    graph = sparse.csr_matrix((np.ones(int(inside.sum()), np.int8), (coo.row[inside], coo.col[inside])),
                              shape=A.shape)
    return connected_components(graph, directed=False)[1]


def _spectral_radius(A: sparse.csr_matrix, inv_diag: np.ndarray) -> float:
    """An upper estimate of the spectral radius of ``D⁻¹ A`` (a few power iterations, seeded)."""
    x = np.random.default_rng(0).standard_normal(A.shape[0])
    for _ in range(12):
        x = inv_diag * (A @ x)
        x /= np.linalg.norm(x)
    # Power iteration approaches ρ from below: 10 % over its 12th step is an upper bound in practice,
    # so ω ρ ≤ 4/3 stays well inside the damped Jacobi's limit ω ρ < 2.
    return 1.1 * float(np.linalg.norm(inv_diag * (A @ x)))


def warn_unconverged(info: int) -> None:
    """CG's result is finite even when it stops early; say so rather than pass it on silently."""
    if info > 0:
        logging.getLogger("usd_hairfield").warning(
            "the field solve stopped after %d conjugate-gradient iterations short of its tolerance; "
            "the hair directions are approximate", info)
