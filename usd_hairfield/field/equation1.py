"""The paper's Equation 1 assembled: the constrained 1-form (Fisher et al. 2007, eq. 6; SPEC §3).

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

How the system is solved (which method, when) is told in :mod:`usd_hairfield.field.solve`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..mesh import geometry
from ..mesh.topology import TriMesh
from . import dec
from .constraints import FieldConstraints

if TYPE_CHECKING:
    from scipy import sparse

#: Diagonal shift of M, relative to its mean diagonal, that removes the harmonic null space: far
#: above rounding (so the LU of a singular M is stable) and far below the constraints' terms (so it
#: moves no direction that a constraint sets).
REGULARISATION = 1e-10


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
    value, weight = constraints.solver_edges   # the authored edges and the combs (field.combs)
    weight = weight / (reference * length)
    target = value * length / reference
    return weight, target


def assemble(mesh: TriMesh, constraints: FieldConstraints) -> tuple[sparse.csr_matrix, np.ndarray]:
    """The regularised system matrix ``M + Zᵀ W Z + εI`` (e × e, CSR) and right-hand side (e,)."""
    from scipy import sparse

    stars, weight, rhs = _terms(mesh, constraints)
    M = dec.hodge_laplacian1(mesh, stars)
    shift = REGULARISATION * max(M.diagonal().mean(), np.finfo(np.float64).tiny)
    return (M + sparse.diags(weight + shift)).tocsr(), rhs


def operator(mesh: TriMesh, constraints: FieldConstraints, dense: bool):
    """Equation 1 as products with the DEC operators, never assembled (for CG: on large meshes the
    assembly, and a product with the assembled matrix, cost more than these four sparse products).
    ``dense``: small meshes apply d0 and d1 with numpy (:class:`dec.Incidence`), without scipy.

    Returns ``(matvec, diagonal, rhs)``; the diagonal is M's own, term by term.
    """
    (star0, star1, star2), weight, rhs = _terms(mesh, constraints)
    if dense:
        D0, D1 = dec.d0_incidence(mesh), dec.d1_incidence(mesh)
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


def _terms(mesh: TriMesh, constraints: FieldConstraints):
    """``((⋆0, ⋆1, ⋆2), edge weights, right-hand side)`` of Equation 1."""
    areas = geometry.triangle_areas(mesh)
    star0, star1, star2 = dec.star0(mesh, areas), dec.star1(mesh), dec.star2(mesh, areas)
    weight, target = edge_penalty(mesh, constraints)
    rhs = (star1 * (dec.d0_incidence(mesh) @ (constraints.vertex / star0))
           + dec.d1_incidence(mesh).T @ (star2 * constraints.triangle) + weight * target)
    return (star0, star1, star2), weight, rhs


def solve_direct(mesh: TriMesh, constraints: FieldConstraints) -> np.ndarray:
    """(e,) the 1-form from a sparse LU of Equation 1: the reference solution.

    COLAMD ordering: MMD_AT_PLUS_A, SuperLU's other choice for a symmetric matrix, is pathological
    on this system.
    """
    from scipy.sparse.linalg import splu

    A, rhs = assemble(mesh, constraints)
    return splu(A.tocsc(), permc_spec="COLAMD").solve(rhs)
