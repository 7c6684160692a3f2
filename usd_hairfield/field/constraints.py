"""The field stage's input: constraints expressed on the triangle mesh."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
        curve (same unit-area units), 0 = unconstrained. See ``field/solve.py``.
    """

    vertex: np.ndarray
    triangle: np.ndarray
    edge_value: np.ndarray
    edge_weight: np.ndarray

    @classmethod
    def none(cls, n_points: int, n_triangles: int, n_edges: int) -> "FieldConstraints":
        return cls(np.zeros(n_points), np.zeros(n_triangles), np.zeros(n_edges), np.zeros(n_edges))

    @property
    def has_edges(self) -> bool:
        return bool(np.any(self.edge_weight > 0))
