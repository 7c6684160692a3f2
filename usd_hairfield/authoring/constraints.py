"""Vertex, face and edge constraints: set from ``{index: value}`` or vertex pairs, read back as the
pipeline reads them.

Edge encoding (SPEC §2.1): an edge is given as a vertex pair ``(a, b)`` with a value ``v``, > 0 meaning
the field follows a → b. The value is written on **one** half-edge, the faceVarying element of the
face corner where the half-edge starts: on a half-edge running a → b as ``+v`` if the mesh has one
(always, for an interior edge of a consistently wound mesh), else on the one running b → a as ``−v``
(a boundary edge wound the other way). The twin half-edge gets 0. Reading combines the half-edges of
an edge that carry a value by averaging their contributions along the edge's ``low → high``
direction (``edge_constraints``), so a value written on either half-edge, or consistently on both,
reads back the same.
"""

from __future__ import annotations

import operator
from collections.abc import Mapping

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import ConstraintError
from ..field.constraints import edge_constraints
from ..mesh.read import read_mesh_input
from ..mesh.topology import half_edges, lookup_keys
from ..schema import rules, tokens
from .prims import check_values, topology, where, with_hair_field, write_primvar


def _set_dense(prim: Usd.Prim, name: str, values) -> None:
    """Author a vertex or face constraint given as ``{index: value}`` or a full array, checked."""
    rule, at = rules.PRIMVARS[name], where(prim)
    domain = rule.interpolations[0]
    what = "point" if domain == UsdGeom.Tokens.vertex else "face"
    size = topology(prim).primvar_sizes[domain]
    if isinstance(values, Mapping):
        try:
            index = np.fromiter((operator.index(k) for k in values), dtype=np.int64, count=len(values))
            given = np.fromiter((float(v) for v in values.values()), dtype=np.float64, count=len(values))
        except (TypeError, ValueError):
            raise ConstraintError(f"{what} constraints must map {what} indices to numbers", prim=at) from None
        if index.size and (index.min() < 0 or index.max() >= size):
            raise ConstraintError(f"{what} index out of range 0..{size - 1}", prim=at)
        dense = np.zeros(size)
        dense[index] = given
    else:
        dense = np.asarray(values, dtype=np.float64).ravel()
        problem = rule.size_problem(len(dense), domain, size)
        if problem:
            raise ConstraintError(problem, prim=at)
    write_primvar(with_hair_field(prim), name, check_values(name, dense, at), domain)


def set_vertex_constraints(mesh_prim: Usd.Prim, strengths) -> None:
    """Author ``primvars:hairfield:vertexConstraint``: > 0 a sink, < 0 a source, 0 none.

    Parameters
    ----------
    strengths : ``{point_index: strength}`` (other points 0) or an (n,) array, n = number of points.
    """
    _set_dense(mesh_prim, tokens.VERTEX_CONSTRAINT, strengths)


def get_vertex_constraints(mesh_prim: Usd.Prim) -> np.ndarray:
    """(n,) float64 vertex constraint of every point as the pipeline reads it, 0 where none."""
    return read_mesh_input(mesh_prim).vertex_constraint


def set_face_constraints(mesh_prim: Usd.Prim, strengths) -> None:
    """Author ``primvars:hairfield:faceConstraint``: > 0 a vortex following the face's orientation.

    Parameters
    ----------
    strengths : ``{face_index: strength}`` (other faces 0) or an (F,) array, F = number of faces.
    """
    _set_dense(mesh_prim, tokens.FACE_CONSTRAINT, strengths)


def get_face_constraints(mesh_prim: Usd.Prim) -> np.ndarray:
    """(F,) float64 face constraint of every authored face as the pipeline reads it, 0 where none."""
    return read_mesh_input(mesh_prim).face_constraint


def _edge_items(edges, at: str) -> tuple[np.ndarray, np.ndarray]:
    """(k, 2) int64 vertex pairs and (k,) float64 values of ``((a, b), value)`` items."""
    items = list(edges.items() if isinstance(edges, Mapping) else edges)
    try:
        pairs = np.array([pair for pair, _ in items], dtype=np.int64).reshape(len(items), 2)
        values = np.array([value for _, value in items], dtype=np.float64).reshape(len(items))
    except (TypeError, ValueError) as exc:
        raise ConstraintError(f"edge constraints must be ((a, b), value) items: {exc}", prim=at) from None
    return pairs, check_values(tokens.EDGE_CONSTRAINT, values, at)


def _edge_weights(weights, n_edges: int, at: str) -> np.ndarray | None:
    """(k,) float64 weights, one per edge, checked by the edge-weight primvar's rule; None stays None."""
    if weights is None:
        return None
    weights = np.asarray(weights, dtype=np.float64)
    weights = np.broadcast_to(weights, (n_edges,)) if weights.ndim == 0 else weights.ravel()
    if len(weights) != n_edges:
        raise ConstraintError(f"{len(weights)} edge weights given for {n_edges} edges", prim=at)
    return check_values(tokens.EDGE_WEIGHT_PRIMVAR, weights, at)


def set_edge_constraints(mesh_prim: Usd.Prim, edges, weights=None) -> None:
    """Author edge constraints given as vertex pairs (see the module docstring for the encoding).

    Parameters
    ----------
    edges : ``[((a, b), value), ...]`` or ``{(a, b): value}``; value > 0: the field follows a → b,
        < 0: it runs b → a. Each edge at most once.
    weights : None (``hairfield:edgeWeight`` applies; an authored ``primvars:hairfield:edgeWeight``
        is blocked), one weight for all, or one per edge (dimensionless, >= 0).

    Raises
    ------
    ConstraintError
        A pair is not an edge of the mesh, an edge is given twice, or a value is not finite.
    """
    mesh = topology(mesh_prim)
    n_points, indices = mesh.n_points, mesh.face_vertex_indices
    at = where(mesh_prim)
    pairs, values = _edge_items(edges, at)
    weights = _edge_weights(weights, len(values), at)

    tail, head = half_edges(mesh.face_vertex_counts, indices)
    n = max(n_points, int(pairs.max(initial=0)) + 1)
    undirected = np.sort(pairs, axis=1) @ np.array([n, 1])
    unique, seen = np.unique(undirected, return_counts=True)
    if np.any(seen > 1):
        a, b = divmod(int(unique[np.argmax(seen)]), n)
        raise ConstraintError(f"edge ({a}, {b}) is given more than once", prim=at)
    # First half-edge running each way; a→b preferred so interior edges keep the user's direction.
    directed, first = np.unique(tail * n + head, return_index=True)
    along = lookup_keys(directed, first, pairs[:, 0] * n + pairs[:, 1])
    against = lookup_keys(directed, first, pairs[:, 1] * n + pairs[:, 0])
    missing = (along < 0) & (against < 0) | (pairs[:, 0] == pairs[:, 1])
    if missing.any():
        listed = ", ".join(f"({a}, {b})" for a, b in pairs[missing][:5])
        raise ConstraintError(f"{int(missing.sum())} vertex pair(s) are not edges of the mesh: {listed}",
                              prim=at)
    use_along = along >= 0
    slot = np.where(use_along, along, against)
    encoded = np.zeros(len(indices))
    encoded[slot] = np.where(use_along, values, -values)

    prim = with_hair_field(mesh_prim)
    write_primvar(prim, tokens.EDGE_CONSTRAINT, encoded, UsdGeom.Tokens.faceVarying)
    if weights is None:
        weight_attr = prim.GetAttribute(tokens.EDGE_WEIGHT_PRIMVAR)
        if weight_attr.HasAuthoredValue():
            weight_attr.Block()
    else:
        encoded_weights = np.zeros(len(indices))
        encoded_weights[slot] = weights
        write_primvar(prim, tokens.EDGE_WEIGHT_PRIMVAR, encoded_weights, UsdGeom.Tokens.faceVarying)


def get_edge_constraints(mesh_prim: Usd.Prim, *, with_weights: bool = False) -> list:
    """The edge constraints as the pipeline reads them, as vertex pairs: the inverse of
    :func:`set_edge_constraints`.

    Returns
    -------
    ``[((a, b), value), ...]`` sorted by ``(a, b)``, with ``a < b`` and the value along a → b (> 0:
    the field follows a → b); only edges with a non-zero value. With ``with_weights``, items are
    ``((a, b), value, weight)``, the weight being ``hairfield:edgeWeight`` where no
    ``primvars:hairfield:edgeWeight`` is authored.
    """
    read = read_mesh_input(mesh_prim)
    values, weights = edge_constraints(read.mesh, read.edge_constraint, read.edge_weight)
    used = np.flatnonzero(values)
    pairs = [(int(a), int(b)) for a, b in read.mesh.edges[used]]
    if with_weights:
        return [(pair, float(v), float(w)) for pair, v, w in zip(pairs, values[used], weights[used])]
    return [(pair, float(v)) for pair, v in zip(pairs, values[used])]
