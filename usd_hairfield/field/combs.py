"""Comb strokes in Equation 1 (SPEC §11): a stroke laid on the skin acts like edge constraints along it.

A stroke is a polyline in the mesh's local space, run from its first point to its last. It is sampled
finely (``SAMPLING`` of the median edge length) and every sample goes to its closest skin point.
Where two consecutive samples lie in triangles that share an edge, the stroke crosses that edge, and
the edge gets the constraint the stroke's direction ``d`` asks of it: its tangential component
``g = d · t`` (``t`` the unit edge, tail → head, ``d`` the unit direction of the stroke on the skin,
strength 1 as an authored edge's ±1) — the Whitney 1-form of the constant field ``d`` on that edge,
divided by the edge's length. The crossings of a triangle's entry and exit edges pin both components
of the field there, so the field near the stroke runs along it.

Weights are per unit length of stroke, so the result does not depend on the resolution: each crossing
stands for the stretch of stroke around it (half-way to the previous and the next crossing, ``λ``),
and its weight is ``W λ / h`` in the units of ``FieldConstraints.edge_weight`` (whose W stands for an
edge's own length ``h``): the penalty is ``W ∫_stroke ((u − d) · t)² dl`` whatever the mesh. Several
crossings of one edge (two strokes, a stroke turning back) combine as weighted least squares.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh.closest import nearest_on_mesh
from ..mesh.geometry import normalize_rows
from ..mesh.topology import TriMesh

#: Samples along a stroke, as a fraction of the median edge length: several per triangle crossed.
SAMPLING = 0.2
#: A stroke farther from the skin than this fraction of the mesh's size (its bounding box diagonal)
#: is warned about; its samples that far do not comb.
FAR = 0.1


@dataclass(frozen=True, eq=False)
class CombProjection:
    """The strokes of one mesh laid on its skin, and what they ask of its edges.

    Attributes
    ----------
    edge_value : (e,) float64, wanted tangential component along each edge (tail → head).
    edge_weight : (e,) float64, weight of that wish (``FieldConstraints.edge_weight`` units), 0 = none.
    paths : one (k, 3) float64 polyline per stroke: its samples on the skin (for the guides).
    distance : (strokes,) float64, the farthest a stroke's sample lies from the skin, scene units.
    far : the distance beyond which samples do not comb (``FAR`` × the mesh's size), scene units.
    """

    edge_value: np.ndarray
    edge_weight: np.ndarray
    paths: tuple[np.ndarray, ...]
    distance: np.ndarray
    far: float


def project_combs(mesh: TriMesh, strokes, weight: float) -> CombProjection:
    """Lay ``strokes`` ((k_i, 3) mesh-local polylines) on the skin with weight ``weight`` per unit length.

    Strokes with fewer than two points, or of zero length, comb nothing.
    """
    lengths = np.linalg.norm(np.diff(mesh.points[mesh.edges], axis=1)[:, 0], axis=1)
    spacing = SAMPLING * float(np.median(lengths)) if len(lengths) else 1.0
    far = FAR * float(np.linalg.norm(np.ptp(mesh.points, axis=0))) if len(mesh.points) else 0.0
    weighted_value, total_weight = np.zeros(mesh.n_edges), np.zeros(mesh.n_edges)
    paths, distance = [], []
    for stroke in strokes:   # a few strokes; each is vectorised over its samples
        samples = _resample(np.asarray(stroke, dtype=np.float64).reshape(-1, 3), spacing)
        triangle, on_skin = nearest_on_mesh(mesh, samples)
        away = np.linalg.norm(samples - on_skin, axis=1)
        distance.append(float(away.max(initial=0.0)))
        near = away <= far
        paths.append(on_skin[near])
        edge, value, stretch = _crossings(mesh, triangle, on_skin, near)
        np.add.at(total_weight, edge, weight * stretch / lengths[edge])
        np.add.at(weighted_value, edge, weight * stretch / lengths[edge] * value)
    value = np.divide(weighted_value, total_weight, out=np.zeros(mesh.n_edges), where=total_weight > 0)
    return CombProjection(value, total_weight, tuple(paths), np.asarray(distance, dtype=np.float64), far)


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline at arc-length steps of at most ``spacing``, its ends included (one point stays one)."""
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    if len(points) < 2 or arc[-1] <= 0:
        return points[:1]
    steps = np.linspace(0.0, arc[-1], int(np.ceil(arc[-1] / spacing)) + 1)
    return np.stack([np.interp(steps, arc, points[:, k]) for k in range(3)], axis=1)


def _crossings(mesh: TriMesh, triangle: np.ndarray, on_skin: np.ndarray, near: np.ndarray):
    """The edges a stroke's skin path crosses: ``(edge, value, stretch)`` per crossing.

    ``value`` is ``d · t`` of the crossed edge, ``stretch`` (scene units) the length of skin path the
    crossing stands for. Steps between triangles that share no edge (past a corner, across a gap)
    cross nothing; the path's length still counts towards its neighbours' stretches.
    """
    step = on_skin[1:] - on_skin[:-1]
    kept = near[1:] & near[:-1]
    step_length = np.where(kept, np.linalg.norm(step, axis=1), 0.0)
    a, b = mesh.tri_edges[triangle[:-1]], mesh.tri_edges[triangle[1:]]
    match = (a[:, :, None] == b[:, None, :]) & (triangle[:-1] != triangle[1:])[:, None, None] & kept[:, None, None]
    crossing = np.flatnonzero(match.any(axis=(1, 2)))
    if crossing.size == 0:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    edge = a[crossing, np.argmax(match[crossing].any(axis=2), axis=1)]
    tail, head = mesh.points[mesh.edges[edge, 0]], mesh.points[mesh.edges[edge, 1]]
    value = np.einsum("ij,ij->i", normalize_rows(step[crossing]), normalize_rows(head - tail))
    # Arc length at each crossing (the middle of its step); each stands for half-way to its neighbours.
    arc = np.r_[0.0, np.cumsum(step_length)]
    at = (arc[crossing] + arc[crossing + 1]) / 2
    bounds = np.r_[arc[0], (at[1:] + at[:-1]) / 2, arc[-1]]
    return edge, value, np.diff(bounds)
