"""The field stage's input: constraints on the triangle mesh, from the authored primvars.

The mesh stage reads the primvars as authored (per point, per face, per face-vertex);
:func:`field_constraints` turns them into :class:`FieldConstraints` on the triangle mesh, in the
units of Equation 1 (:mod:`usd_hairfield.field.equation1`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConstraintError
from ..mesh.geometry import triangle_areas, valid_triangles
from ..mesh.topology import TriMesh, edge_index, half_edges


@dataclass(frozen=True, eq=False)
class FieldConstraints:
    """Constraints on the triangle mesh, in the units the solver's convention states.

    Attributes
    ----------
    vertex : (n,) float64. Integrated divergence at each point: > 0 sink, < 0 source, 0 none.
    triangle : (m,) float64. Integrated circulation of each triangle: > 0 counter-clockwise about the
        triangle's (right-handed) normal, < 0 clockwise, 0 none. A polygon's value is already split
        over its triangles by area.
    edge_value : (e,) float64. Wanted tangential component ``u · t`` of the field along each edge,
        oriented tail → head (``TriMesh.edges``), measured as if the edge's connected component had
        unit area; only edges with ``edge_weight > 0`` are constrained.
    edge_weight : (e,) float64. Weight W of each edge constraint, per unit length of constrained
        curve (same unit-area units), 0 = unconstrained. See :mod:`usd_hairfield.field.equation1`.
    comb_value, comb_weight : (e,) float64 or None. What comb strokes ask of the edges they cross,
        in the units of ``edge_value`` and ``edge_weight`` (:mod:`usd_hairfield.field.combs`); kept
        apart from the authored edges so the guides draw each for what it is.
    """

    vertex: np.ndarray
    triangle: np.ndarray
    edge_value: np.ndarray
    edge_weight: np.ndarray
    comb_value: np.ndarray | None = None
    comb_weight: np.ndarray | None = None

    @classmethod
    def none(cls, n_points: int, n_triangles: int, n_edges: int) -> "FieldConstraints":
        return cls(np.zeros(n_points), np.zeros(n_triangles), np.zeros(n_edges), np.zeros(n_edges))

    @property
    def has_edges(self) -> bool:
        return bool(np.any(self.solver_edges[1] > 0))

    @property
    def solver_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """``(value, weight)`` per edge of the authored edges and the combs together: the weighted
        least-squares combination of their penalties (Equation 1 sees one constraint per edge)."""
        value, weight = np.asarray(self.edge_value, np.float64), np.asarray(self.edge_weight, np.float64)
        if self.comb_weight is None:
            return value, weight
        total = weight + self.comb_weight
        combined = np.divide(weight * value + self.comb_weight * self.comb_value, total,
                             out=np.zeros_like(total), where=total > 0)
        return combined, total


def triangle_constraints(mesh: TriMesh, face_values: np.ndarray) -> np.ndarray:
    """(m,) a polygon's integrated vortex strength split over its triangles by area.

    The triangles are right-handed (``TriMesh``), so a positive value keeps turning
    counter-clockwise seen from the front side, whatever the authored ``orientation``.
    """
    areas = np.where(valid_triangles(mesh), triangle_areas(mesh), 0.0)
    face_area = np.bincount(mesh.tri_face, weights=areas, minlength=mesh.n_faces)
    share = np.divide(areas, face_area[mesh.tri_face], out=np.zeros_like(areas),
                      where=face_area[mesh.tri_face] > 0)
    return np.asarray(face_values, dtype=np.float64)[mesh.tri_face] * share


def edge_constraints(mesh: TriMesh, half_edge_values: np.ndarray, half_edge_weights: np.ndarray):
    """Per face-vertex edge constraints (SPEC §2.1) → (value, weight) per edge of ``mesh.edges``.

    The value at face-vertex *k* constrains the edge from that corner to the next corner of the same
    face: > 0 along it, < 0 against it. Each half-edge's value is turned to the edge's orientation
    (tail → head); where both half-edges of an edge carry values, the edge gets their mean (so "a→b
    along" plus "b→a against" is one constraint of that strength, not twice it) and the mean of their
    weights.

    Returns
    -------
    value : (e,) float64, wanted tangential component along tail → head.
    weight : (e,) float64, W of every edge; 0 where the edge is not constrained.
    """
    values = np.asarray(half_edge_values, dtype=np.float64)
    weights = np.asarray(half_edge_weights, dtype=np.float64)
    n_edges = mesh.n_edges
    value = np.zeros(n_edges)
    weight = np.zeros(n_edges)
    active = np.flatnonzero(values != 0)
    if active.size == 0:
        return value, weight
    tail, head = half_edges(mesh.face_vertex_counts, mesh.face_vertex_indices)
    tail, head = tail[active], head[active]
    edge = edge_index(mesh, tail, head)
    found = edge >= 0
    edge, signed = edge[found], (values[active] * np.where(tail < head, 1.0, -1.0))[found]
    uses = np.bincount(edge, minlength=n_edges)
    np.add.at(value, edge, signed)
    np.add.at(weight, edge, weights[active][found])
    used = uses > 0
    value[used] /= uses[used]
    weight[used] /= uses[used]
    weight[value == 0] = 0.0
    return value, weight


def field_constraints(mesh: TriMesh, vertex_values, face_values, half_edge_values,
                      half_edge_weights) -> FieldConstraints:
    """All authored constraints of a mesh as :class:`FieldConstraints` on its triangle mesh."""
    value, weight = edge_constraints(mesh, half_edge_values, half_edge_weights)
    return FieldConstraints(
        vertex=np.asarray(vertex_values, dtype=np.float64),
        triangle=triangle_constraints(mesh, face_values),
        edge_value=value, edge_weight=weight)


def authored_constraints(source) -> FieldConstraints:
    """:func:`field_constraints` of a mesh as the mesh stage read it (a ``mesh.read.MeshInput``)."""
    return field_constraints(source.mesh, source.vertex_constraint, source.face_constraint,
                             source.edge_constraint, source.edge_weight)


def check_constraints(mesh: TriMesh, constraints: FieldConstraints) -> None:
    """Raise :class:`ConstraintError` when a constraint array has the wrong size or is not finite."""
    expected = {"vertex": mesh.n_points, "triangle": len(mesh.triangles),
                "edge_value": mesh.n_edges, "edge_weight": mesh.n_edges}
    if constraints.comb_weight is not None:
        expected.update(comb_value=mesh.n_edges, comb_weight=mesh.n_edges)
    for name, size in expected.items():
        values = np.asarray(getattr(constraints, name))
        if values.shape != (size,):
            raise ConstraintError(f"field constraint '{name}' has shape {values.shape}, expected ({size},)")
        if not np.isfinite(values).all():
            raise ConstraintError(f"field constraint '{name}' has non-finite values")
    for name in ("edge_weight", "comb_weight"):
        if name in expected and (np.asarray(getattr(constraints, name)) < 0).any():
            raise ConstraintError(f"field constraint '{name}' has negative weights")


def unconstrained_components(mesh: TriMesh, constraints: FieldConstraints) -> tuple[int, ...]:
    """Ids of the connected components that carry triangles but no non-zero constraint at all."""
    k = mesh.n_components
    active = np.bincount(mesh.vertex_component, weights=np.abs(constraints.vertex), minlength=k)
    active += np.bincount(mesh.triangle_component, weights=np.abs(constraints.triangle), minlength=k)
    value, weight = constraints.solver_edges
    pull = np.abs(weight * value)
    active += np.bincount(mesh.vertex_component[mesh.edges[:, 0]], weights=pull, minlength=k)
    has_triangles = np.bincount(mesh.triangle_component, minlength=k) > 0
    return tuple(int(i) for i in np.flatnonzero(has_triangles & (active == 0)))
