"""Whitney interpolation of the solved 1-form into hair directions (the paper's method, SPEC §3).

The Whitney vector of the 1-form ``c`` on triangle (i, j, k) at areal coordinates α is
``u = Σ c_ij (α_i ∇α_j − α_j ∇α_i)`` with ``∇α_i = N × (p_k − p_j) / (2A)`` (Fisher et al. 2007, eq. 4).
It is evaluated at the three corners of every triangle and averaged per point (plain mean, as the
paper); a hair at barycentric β gets the blend ``Σ β_k v_k`` of its triangle's point vectors, projected
onto the tangent plane of the blended smooth normal and normalised.

Where the blend vanishes (at a source or sink point) the Whitney vector at that exact point of the
triangle is used; where that vanishes too, and on components without constraints, the *fallback*
direction: a given vector (the pipeline passes "down", −upAxis in mesh space) projected onto the
tangent plane at the point itself, or a second fixed axis where the first is nearly normal to the skin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..mesh import geometry
from ..mesh.topology import TriMesh

#: A blended vector shorter than this fraction of its corners' longest vector counts as vanished.
VANISHING_FRACTION = 1e-6
#: A fallback vector whose tangential part is shorter than this (it is within ~0.6° of the normal)
#: is replaced by the second axis.
FALLBACK_TANGENT_MIN = 1e-2


def barycentric_gradients(mesh: TriMesh) -> np.ndarray:
    """(m, 3, 3) ``∇α_k`` of each corner's areal coordinate, 1 / scene units; 0 on degenerate triangles."""
    p = geometry.triangle_corners(mesh)
    cross = geometry.triangle_cross(mesh)                       # 2A · N
    double_area_sq = np.einsum("ti,ti->t", cross, cross)        # (2A)²
    valid = geometry.valid_triangles(mesh)
    inv = np.divide(1.0, double_area_sq, out=np.zeros_like(double_area_sq), where=valid)
    # N × e / (2A) = (2A N) × e / (2A)², e = p_k − p_j the edge opposite corner i; corner by corner,
    # (m, 3) at a time (no (m, 3, 3) fancy-indexed temporaries)
    gradients = np.empty((len(inv), 3, 3))
    for i in range(3):
        gradients[:, i] = np.cross(cross, p[(i + 2) % 3] - p[(i + 1) % 3]) * inv[:, None]
    return gradients


def _oriented_one_form(mesh: TriMesh, one_form: np.ndarray) -> np.ndarray:
    """(m, 3) the 1-form along corner k → k+1 of every triangle."""
    return one_form[mesh.tri_edges] * mesh.tri_edge_sign


def whitney_vectors(mesh: TriMesh, one_form: np.ndarray, triangle: np.ndarray,
                    barycentric: np.ndarray, gradients: np.ndarray | None = None) -> np.ndarray:
    """(h, 3) Whitney vector of ``one_form`` at points ``barycentric`` (h, 3) of triangles ``triangle`` (h,).

    Units: 1-form units per scene unit (the field's magnitude); in the triangle's plane.
    """
    gradients = barycentric_gradients(mesh) if gradients is None else gradients
    grad = gradients[triangle]                                  # (h, 3 corners, 3)
    c = _oriented_one_form(mesh, one_form)[triangle]            # (h, 3): edge k → k+1
    b = barycentric
    nxt = [1, 2, 0]
    # Σ_k c_{k,k+1} (β_k ∇α_{k+1} − β_{k+1} ∇α_k)
    return np.einsum("hk,hki->hi", c * b, grad[:, nxt]) - np.einsum("hk,hki->hi", c * b[:, nxt], grad)


def corner_vectors(mesh: TriMesh, one_form: np.ndarray, gradients: np.ndarray | None = None) -> np.ndarray:
    """(m, 3 corners, 3) the Whitney vector at each triangle corner (0 on degenerate triangles).

    At corner k it is ``c_{k,k+1} ∇α_{k+1} − c_{k+2,k} ∇α_{k+2}``.
    """
    gradients = barycentric_gradients(mesh) if gradients is None else gradients
    c = _oriented_one_form(mesh, one_form)
    return (c[:, :, None] * gradients[:, [1, 2, 0]]
            - c[:, [2, 0, 1], None] * gradients[:, [2, 0, 1]])


def average_vertex_vectors(mesh: TriMesh, corners: np.ndarray) -> np.ndarray:
    """(n, 3) plain mean of the corner vectors (m, 3, 3) over the valid triangles at each point."""
    valid = np.repeat(geometry.valid_triangles(mesh), 3)
    index = mesh.triangles.ravel()[valid]
    flat = corners.reshape(-1, 3)[valid]
    count = np.bincount(index, minlength=mesh.n_points)
    sums = np.stack([np.bincount(index, weights=flat[:, i], minlength=mesh.n_points) for i in range(3)],
                    axis=1)
    return sums / np.maximum(count, 1)[:, None]


def tangent_fallback(normals: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """(h, 3) unit tangent directions from a fixed vector, for unit ``normals`` (h, 3).

    ``fallback`` is projected onto each tangent plane; where it is nearly normal to the skin the
    coordinate axis least aligned with it is projected instead.
    """
    fallback = np.asarray(fallback, dtype=np.float64)
    second = np.zeros(3)
    second[np.argmin(np.abs(fallback))] = 1.0
    first = fallback - np.einsum("hi,i->h", normals, fallback)[:, None] * normals
    other = second - np.einsum("hi,i->h", normals, second)[:, None] * normals
    use_first = geometry.row_norms(first)[:, None] > FALLBACK_TANGENT_MIN
    return geometry.normalize_rows(np.where(use_first, first, other))


@dataclass(frozen=True, eq=False)
class TangentField:
    """The solved field of one mesh, ready to be sampled anywhere on it.

    Attributes
    ----------
    one_form : (e,) float64, the solved 1-form (dimensionless, per edge tail → head).
    vertex_vectors : (n, 3) float64, averaged Whitney vectors (1 / scene units); unit fallback
        directions on the unconstrained components.
    vertex_normals : (n, 3) float64, unit smooth normals.
    unconstrained_components : ids of the components that had no constraint.
    fallback : (3,) float64, the unit fallback vector (mesh space).
    """

    one_form: np.ndarray
    vertex_vectors: np.ndarray
    vertex_normals: np.ndarray
    unconstrained_components: tuple[int, ...]
    fallback: np.ndarray

    def normals(self, mesh: TriMesh, triangle: np.ndarray, barycentric: np.ndarray) -> np.ndarray:
        """(h, 3) unit smooth normals at points ``barycentric`` (h, 3) of triangles ``triangle`` (h,)."""
        # Rows are gathered by np.take: several times faster than fancy indexing, the same values.
        corners = np.take(mesh.triangles, np.asarray(triangle, dtype=np.int64), axis=0)
        blend = geometry.corner_blend(self, "vertex_normals", corners, barycentric)
        # Opposite normals at the corners (a fold) can cancel: the face's own normal is then the skin's.
        folded = ~(geometry.row_norms(blend) > 1e-6)
        if folded.any():
            p = mesh.points[corners[folded]]
            blend[folded] = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        return geometry.normalize_rows(blend)

    def directions(self, mesh: TriMesh, triangle: np.ndarray, barycentric: np.ndarray,
                   normals: np.ndarray | None = None) -> np.ndarray:
        """(h, 3) unit field directions, tangent to the smooth normal, at the given points.

        Parameters
        ----------
        mesh : the mesh the field was solved on.
        triangle : (h,) int, triangle index of each point.
        barycentric : (h, 3) float, weights of ``mesh.triangles[triangle]``'s corners (sum 1).
        normals : (h, 3) float, ``self.normals(mesh, triangle, barycentric)`` when the caller has
            them already (they are not computed again); computed when ``None``.
        """
        triangle = np.asarray(triangle, dtype=np.int64)
        barycentric = np.asarray(barycentric, dtype=np.float64).reshape(-1, 3)
        if len(triangle) != len(barycentric):
            raise InputError(f"{len(triangle)} triangles but {len(barycentric)} barycentric coordinates")
        if normals is None:
            normals = self.normals(mesh, triangle, barycentric)
        elif np.shape(normals) != barycentric.shape:
            raise InputError(f"{len(barycentric)} points but normals of shape {np.shape(normals)}")
        corner_index = np.take(mesh.triangles, triangle, axis=0)         # (h, 3)
        # The longest corner vector per triangle, then gathered: cheaper than per point's corners.
        longest = geometry.row_norms(self.vertex_vectors)[mesh.triangles].max(axis=1, initial=0.0)
        tiny = VANISHING_FRACTION * longest[triangle]
        vectors = geometry.project_to_tangent(
            geometry.corner_blend(self, "vertex_vectors", corner_index, barycentric), normals)
        vanished = geometry.row_norms(vectors) <= tiny
        idle = np.isin(mesh.triangle_component[triangle], self.unconstrained_components)
        vanished &= ~idle
        if vanished.any():
            rows = np.flatnonzero(vanished)
            exact = whitney_vectors(mesh, self.one_form, triangle[rows], barycentric[rows])
            vectors[rows] = geometry.project_to_tangent(exact, normals[rows])
            vanished[rows] = geometry.row_norms(vectors[rows]) <= tiny[rows]
        # Only where it is used: few points need it, and it costs as much as the blend.
        fall = vanished | idle
        if fall.any():
            vectors[fall] = tangent_fallback(normals[fall], self.fallback)
        return geometry.normalize_rows(vectors)


def interpolate_field(mesh: TriMesh, one_form: np.ndarray, unconstrained: tuple[int, ...] = (),
                      fallback=(0.0, -1.0, 0.0)) -> TangentField:
    """Build the :class:`TangentField` of a solved 1-form (per-point Whitney averages and normals)."""
    fallback = np.asarray(fallback, dtype=np.float64)
    if fallback.shape != (3,) or not np.isfinite(fallback).all() or not np.linalg.norm(fallback) > 0:
        raise InputError(f"the fallback direction must be a finite non-zero 3-vector, got {fallback}")
    fallback = fallback / np.linalg.norm(fallback)
    normals = geometry.vertex_normals(mesh)
    vectors = average_vertex_vectors(mesh, corner_vectors(mesh, one_form))
    idle = np.isin(mesh.vertex_component, unconstrained)
    vectors[idle] = tangent_fallback(normals[idle], fallback)
    return TangentField(one_form=one_form, vertex_vectors=vectors, vertex_normals=normals,
                        unconstrained_components=tuple(unconstrained), fallback=fallback)

