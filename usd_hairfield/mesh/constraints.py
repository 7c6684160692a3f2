"""Authored constraint primvars (points, faces, face-vertices) → constraints on the triangle mesh."""

from __future__ import annotations

import numpy as np

from ..field.constraints import FieldConstraints
from .geometry import triangle_areas, valid_triangles
from .topology import TriMesh, edge_index, half_edges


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
