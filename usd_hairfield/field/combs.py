"""Comb strokes in Equation 1 (SPEC §11): a stroke laid on the skin acts like edge constraints along it.

A stroke is a polyline in the mesh's local space, run from its first point to its last. It is sampled
finely (``SAMPLING`` of the median edge length) and every sample goes to its closest skin point, in
some triangle. There the stroke asks for the field ``d``, the unit direction of its path on the skin
(strength 1, as an authored edge's ±1): the Whitney 1-form of the constant field ``d`` on the
triangle's three edges, ``g = d · t`` on each (``t`` the unit edge, tail → head), which is what an
edge constraint asks of one edge. A triangle's three edges pin both components of the field, so
the field near the stroke runs along it whether the stroke crosses the edges or runs along them.

Weights are per unit length of stroke, so the result does not depend on the resolution: each sample
stands for the stretch of path around it (half-way to its neighbours, ``λ``), shared by its
triangle's edges: ``(2/3) W λ / h`` each in the units of ``FieldConstraints.edge_weight`` (whose W
stands for an edge's own length ``h``). For a field off by ``δ`` in an equilateral triangle the three
edges' ``(δ · t)²`` sum to ``(3/2)|δ|²``, so the penalty is ``W ∫_stroke |u − d|² dl`` on any mesh.
Several wishes on one edge (neighbouring samples, two strokes) combine as weighted least squares.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..mesh.closest import nearest_on_mesh
from ..mesh.geometry import normalize_rows, resample_polyline
from ..mesh.topology import TriMesh
from .constraints import FieldConstraints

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
        samples = resample_polyline(np.asarray(stroke, dtype=np.float64).reshape(-1, 3), spacing)
        triangle, on_skin = nearest_on_mesh(mesh, samples)
        away = np.linalg.norm(samples - on_skin, axis=1)
        distance.append(float(away.max(initial=0.0)))
        near = away <= far
        paths.append(on_skin[near])
        edge, value, stretch = _edge_wishes(mesh, triangle, on_skin, near)
        pull = (2.0 / 3.0) * weight * stretch / lengths[edge]
        np.add.at(total_weight, edge, pull)
        np.add.at(weighted_value, edge, pull * value)
    value = np.divide(weighted_value, total_weight, out=np.zeros(mesh.n_edges), where=total_weight > 0)
    return CombProjection(value, total_weight, tuple(paths), np.asarray(distance, dtype=np.float64), far)


def _edge_wishes(mesh: TriMesh, triangle: np.ndarray, on_skin: np.ndarray, near: np.ndarray):
    """What a stroke's skin path asks of the edges of the triangles it passes: ``(edge, value,
    stretch)``, three per sample near the skin.

    ``value`` is ``d · t`` of the edge, with ``d`` the path's direction at the sample in the
    triangle's plane; ``stretch`` (scene units) the length of path the sample stands for.
    """
    step = np.where((near[1:] & near[:-1])[:, None], on_skin[1:] - on_skin[:-1], 0.0)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(step, axis=1))]
    # Each sample stands for half of the steps on either side of it; its direction is theirs.
    stretch = np.diff(np.r_[arc[0], (arc[1:] + arc[:-1]) / 2, arc[-1]])
    direction = np.zeros_like(on_skin)
    direction[:-1] += step
    direction[1:] += step
    normal = np.cross(*(mesh.points[mesh.triangles[triangle]][:, k] - mesh.points[mesh.triangles[triangle]][:, 0]
                        for k in (1, 2)))
    normal = normalize_rows(normal)
    direction -= np.einsum("ij,ij->i", direction, normal)[:, None] * normal
    keep = np.flatnonzero(near & (np.linalg.norm(direction, axis=1) > 0) & (stretch > 0))
    edge = mesh.tri_edges[triangle[keep]].ravel()
    tail, head = mesh.points[mesh.edges[edge, 0]], mesh.points[mesh.edges[edge, 1]]
    value = np.einsum("ij,ij->i", np.repeat(normalize_rows(direction[keep]), 3, axis=0),
                      normalize_rows(head - tail))
    return edge, value, np.repeat(stretch[keep], 3)


def with_combs(constraints: FieldConstraints, mesh: TriMesh, strokes, weight: float
               ) -> tuple[FieldConstraints, CombProjection | None, list[str]]:
    """The constraints with the comb strokes added, their projection, and a warning per stroke far
    from the skin.

    Parameters
    ----------
    strokes : objects with ``name`` and ``points`` ((k, 3) mesh-local), e.g. ``mesh.combs.CombStroke``.
    weight : ``hairfield:combWeight``, per unit length of stroke.
    """
    if not strokes:
        return constraints, None, []
    projection = project_combs(mesh, [stroke.points for stroke in strokes], weight)
    warnings = [f"comb stroke {stroke.name} lies up to {away:.3g} scene units from the skin, farther than "
                f"a tenth of the mesh's size ({projection.far:.3g}); "
                + ("it combs nothing" if not len(path) else "only its part nearer the skin combs")
                for stroke, away, path in zip(strokes, projection.distance, projection.paths)
                if away > projection.far]
    combined = replace(constraints, comb_value=projection.edge_value, comb_weight=projection.edge_weight)
    return combined, projection, warnings
