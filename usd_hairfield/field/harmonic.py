"""Harmonic 1-forms: how many a mesh carries (its topology) and a basis of them.

M of Equation 1 vanishes on them, so they decide the solver (:mod:`usd_hairfield.field.solve`) and
the edge CG resolves them exactly (:mod:`usd_hairfield.field.edge_cg`).
"""

from __future__ import annotations

import numpy as np

from ..mesh.topology import TriMesh, closed_components
from .split import CG_RTOL, ScalarProblems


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
    count = np.where(closed_components(mesh), 2 - chi, 1 - chi)
    return int(np.clip(count[faces > 0], 0, None).sum())


def harmonic_basis(problems: ScalarProblems, count: int) -> np.ndarray:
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
