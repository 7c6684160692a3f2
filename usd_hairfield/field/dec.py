"""Discrete exterior calculus operators on a :class:`~usd_hairfield.mesh.topology.TriMesh`.

Exterior derivatives are ``scipy.sparse`` CSR matrices (scipy is imported by the functions that
build them, so that the stars alone do not load it), or :class:`Incidence` operators that multiply
vectors with numpy alone (Equation 1's right-hand side at every size; the small-mesh solves, which
load no scipy); the diagonal Hodge stars are returned as 1-D float64 arrays (their diagonals),
which is how the solver uses them (``star1[:, None] * A``).

References: M. Desbrun, E. Kanso, Y. Tong, "Discrete differential forms for computational modeling"
(SIGGRAPH 2006 course); M. Fisher, P. Schröder, M. Desbrun, H. Hoppe, "Design of tangent vector
fields", ACM TOG 26(3), 2007 (the operators of the paper's Equation 1).

Degenerate triangles (``geometry.valid_triangles`` false) contribute nothing to the stars: their ⋆2
entry is 0 and their cotangent terms are 0, so no operator is ever inf or NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..mesh import geometry
from ..mesh.topology import TriMesh

if TYPE_CHECKING:
    from scipy import sparse

#: Dual areas below this fraction of the mean dual area are clamped to it, so ⋆0⁻¹ stays finite at
#: points that touch only degenerate triangles (or none).
MIN_DUAL_AREA_FRACTION = 1e-12


def d0(mesh: TriMesh) -> sparse.csr_matrix:
    """Exterior derivative on 0-forms (the signed edge–vertex incidence).

    Returns
    -------
    (e, n) CSR matrix, +1 at each edge's head and −1 at its tail (``mesh.edges`` is ``(tail, head)``).
    """
    return d0_incidence(mesh).sparse()


def d1(mesh: TriMesh) -> sparse.csr_matrix:
    """Exterior derivative on 1-forms (the signed triangle–edge incidence).

    Returns
    -------
    (m, e) CSR matrix: ``tri_edge_sign[t, k]`` at ``(t, tri_edges[t, k])``, so that ``d1 @ c`` is the
    circulation of ``c`` counter-clockwise about each triangle's right-handed normal.
    """
    return d1_incidence(mesh).sparse()


def vector_one_form(mesh: TriMesh) -> sparse.csr_matrix:
    """The 1-form of a piecewise-linear ambient vector field: ``c_e = ∫_e u · dl``, which is
    ``(u_tail + u_head) / 2 · (p_head − p_tail)`` for ``u`` linear along the edge (the interpolation
    Π of Hiptmair & Xu, "Nodal auxiliary space preconditioning in H(curl) and H(div) spaces",
    SIAM J. Numer. Anal. 45(6), 2007).

    Returns
    -------
    (e, 3n) CSR matrix acting on ``u.ravel()`` for ``u`` (n, 3) in scene units per scene unit of
    ``c`` (so that the product is dimensionless, as a 1-form is).
    """
    from scipy import sparse

    tangent = mesh.points[mesh.edges[:, 1]] - mesh.points[mesh.edges[:, 0]]
    columns = 3 * mesh.edges[:, :, None] + np.arange(3)                       # (e, 2, 3)
    values = np.broadcast_to(0.5 * tangent[:, None, :], columns.shape)
    rows = np.repeat(np.arange(mesh.n_edges), 6)
    return sparse.csr_matrix((values.ravel(), (rows, columns.ravel())),
                             shape=(mesh.n_edges, 3 * mesh.n_points))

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

    def sparse(self) -> sparse.csr_matrix:
        """The same matrix (not transposed) as a ``scipy.sparse`` CSR matrix."""
        from scipy import sparse

        return sparse.csr_matrix((self.signs, (self.rows, self.cols)), shape=self.shape)


def d0_incidence(mesh: TriMesh) -> Incidence:
    """:func:`d0` as an :class:`Incidence`."""
    e = mesh.n_edges
    return Incidence(np.repeat(np.arange(e), 2), mesh.edges.ravel(), np.tile([-1.0, 1.0], e),
                     (e, mesh.n_points))


def d1_incidence(mesh: TriMesh, valid: np.ndarray | None = None) -> Incidence:
    """:func:`d1` as an :class:`Incidence`, restricted to the ``valid`` triangles' rows when given."""
    valid = np.ones(len(mesh.triangles), dtype=bool) if valid is None else valid
    rows = np.repeat(np.arange(int(valid.sum())), 3)
    return Incidence(rows, mesh.tri_edges[valid].ravel(), mesh.tri_edge_sign[valid].ravel().astype(np.float64),
                     (int(valid.sum()), mesh.n_edges))


def corner_cotangents(mesh: TriMesh, valid: np.ndarray | None = None) -> np.ndarray:
    """(m, 3) cotangent of the angle at each triangle corner, 0 on degenerate triangles (dimensionless)."""
    areas = geometry.triangle_areas(mesh)
    valid = geometry.valid_triangles(mesh, areas) if valid is None else valid
    p = geometry.triangle_corners(mesh)
    # Corner k: (p[k+1] − p[k]) · (p[k+2] − p[k]), column by column (no (m, 3, 3) temporaries).
    dot = np.stack([np.einsum("ti,ti->t", p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]) for k in range(3)],
                   axis=1)
    # |a × b| is twice the triangle's area at every corner
    double_area = np.broadcast_to(2.0 * areas[:, None], dot.shape)
    return np.divide(dot, double_area, out=np.zeros_like(dot), where=valid[:, None] & (double_area > 0))


def star0(mesh: TriMesh, areas: np.ndarray | None = None) -> np.ndarray:
    """Hodge star on 0-forms: the barycentric dual area of every point.

    Returns
    -------
    (n,) float64, scene units²: a third of the area of each valid triangle around the point, clamped
    below to ``MIN_DUAL_AREA_FRACTION`` × the mean so that ``1 / star0`` is always finite.
    """
    areas = geometry.triangle_areas(mesh) if areas is None else areas
    valid = geometry.valid_triangles(mesh, areas)
    third = np.where(valid, areas, 0.0) / 3.0
    dual = np.bincount(mesh.triangles.ravel(), weights=np.repeat(third, 3), minlength=mesh.n_points)
    floor = MIN_DUAL_AREA_FRACTION * max(dual.mean(), np.finfo(np.float64).tiny)
    return np.maximum(dual, floor)


def star1(mesh: TriMesh, valid: np.ndarray | None = None) -> np.ndarray:
    """Hodge star on 1-forms: the cotangent weight of every edge.

    Returns
    -------
    (e,) float64, dimensionless: ``(cot α + cot β) / 2`` over the angles opposite the edge (one term on
    a boundary edge). Negative for obtuse pairs and zero on, e.g., a square's diagonal; never inverted.
    """
    cot = corner_cotangents(mesh, valid)
    # The angle at corner k is opposite the edge from corner k+1 to corner k+2, i.e. tri_edges[:, k+1].
    opposite_edge = mesh.tri_edges[:, [1, 2, 0]]
    return 0.5 * np.bincount(opposite_edge.ravel(), weights=cot.ravel(), minlength=mesh.n_edges)


def star2(mesh: TriMesh, areas: np.ndarray | None = None) -> np.ndarray:
    """Hodge star on 2-forms: one over each triangle's area.

    Returns
    -------
    (m,) float64, 1 / scene units²; 0 on degenerate triangles.
    """
    areas = geometry.triangle_areas(mesh) if areas is None else areas
    valid = geometry.valid_triangles(mesh, areas)
    return np.divide(1.0, areas, out=np.zeros_like(areas), where=valid)


def cotangent_laplacian(mesh: TriMesh, weights: np.ndarray | None = None) -> sparse.csr_matrix:
    """(n, n) positive semi-definite cotangent Laplacian ``L = d0ᵀ ⋆1 d0`` (dimensionless).

    It is the P1 finite-element stiffness matrix, so it is PSD even with obtuse triangles; its kernel
    is the constants on each connected component. ``weights`` is ``star1(mesh)`` when already known.
    """
    from scipy import sparse

    D0 = d0(mesh)
    weights = star1(mesh) if weights is None else weights
    return (D0.T @ sparse.diags(weights) @ D0).tocsr()


def hodge_laplacian1(mesh: TriMesh, stars: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                     ) -> sparse.csr_matrix:
    """(e, e) ``M = d1ᵀ ⋆2 d1 + ⋆1 d0 ⋆0⁻¹ d0ᵀ ⋆1``, the weak Hodge Laplacian of Fisher et al. (Eq. 1).

    Both terms have the form ``Bᵀ D B`` with ``D ≥ 0``, so M is PSD whatever the signs of ⋆1.
    ``stars`` is ``(star0, star1, star2)`` when the caller has them already. Units: 1 / scene units².
    """
    from scipy import sparse

    if stars is None:
        areas = geometry.triangle_areas(mesh)
        stars = star0(mesh, areas), star1(mesh), star2(mesh, areas)
    D1 = d1(mesh)
    B = sparse.diags(stars[1]) @ d0(mesh)
    return (D1.T @ sparse.diags(stars[2]) @ D1 + B @ sparse.diags(1.0 / stars[0]) @ B.T).tocsr()
