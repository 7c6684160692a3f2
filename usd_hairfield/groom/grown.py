"""A chunk of grown hairs (:class:`Coat`): its arrays, the hairs picked from it, and a chunk put
together from the pieces it is grown in."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable

import numpy as np

from ..ragged import ragged_arange


@dataclass(frozen=True, eq=False)
class Coat:
    """One chunk of hairs, everything mesh-local.

    Attributes
    ----------
    points : (P, 3) float32 curve points, scene units; each hair's first point is its root.
    curve_vertex_counts : (h,) int32 points per hair.
    widths : (P,) float32 hair diameter at every point, scene units.
    type_id : (h,) int32 index into ``type_names``; type_names : tuple of str;
    type_colors : (T, 3) float32 display colours.
    root_triangle : (h,) int64 index into ``mesh.triangles``.
    root_barycentric : (h, 3) float64 weights for the corners of ``mesh.triangles[root_triangle]``.
    root_direction : (h, 3) float32 unit tangent field direction at the root.
    region_id : (h,) int32 index into ``region_names``, -1 for none; region_names : tuple of str.
    """

    points: np.ndarray
    curve_vertex_counts: np.ndarray
    widths: np.ndarray
    type_id: np.ndarray
    type_names: tuple[str, ...]
    type_colors: np.ndarray
    root_triangle: np.ndarray
    root_barycentric: np.ndarray
    root_direction: np.ndarray
    region_id: np.ndarray
    region_names: tuple[str, ...]

    @property
    def n_hairs(self) -> int:
        return len(self.curve_vertex_counts)

    def select(self, local: np.ndarray) -> "Coat":
        """The hairs ``local`` ((k,) ascending indices into this chunk), with their points."""
        counts = self.curve_vertex_counts
        first = np.cumsum(counts, dtype=np.int64) - counts
        run, offset = ragged_arange(counts[local])
        points = first[local][run] + offset
        return replace(self, **{name: getattr(self, name)[points if name in _POINT_FIELDS else local]
                                for name in _OWN_FIELDS})

    @staticmethod
    def join(coats: list["Coat"]) -> "Coat":
        """One coat of consecutive pieces of the same plan, in their order."""
        if len(coats) == 1:
            return coats[0]
        return Coat.filled(coats, sum(c.n_hairs for c in coats), sum(len(c.points) for c in coats))

    @staticmethod
    def filled(pieces: Iterable["Coat"], n_hairs: int, max_points: int) -> "Coat":
        """One coat of ``n_hairs`` hairs with at most ``max_points`` points from consecutive pieces of
        the same plan, in their order, each copied into place as it comes: the pieces may be
        grown meanwhile (a lazy iterable), and the coat is never held twice.

        Its points and widths are the first of ``max_points`` rows: pages past the points written
        are never touched, so a generous ``max_points`` costs address space, not memory.
        """
        arrays, shared, hair, point = None, {}, 0, 0
        for piece in pieces:
            if arrays is None:
                shared = {name: getattr(piece, name) for name in _SHARED_FIELDS}
                arrays = {name: np.empty(((max_points if name in _POINT_FIELDS else n_hairs),)
                                         + getattr(piece, name).shape[1:], getattr(piece, name).dtype)
                          for name in _OWN_FIELDS}
            for name in _OWN_FIELDS:
                first = point if name in _POINT_FIELDS else hair
                values = getattr(piece, name)
                arrays[name][first:first + len(values)] = values
            hair, point = hair + piece.n_hairs, point + len(piece.points)
        if hair != n_hairs:
            raise ValueError(f"the pieces hold {hair} hairs, not {n_hairs}")
        return Coat(**shared, **{name: values[:point] if name in _POINT_FIELDS else values
                                 for name, values in arrays.items()})


#: Fields of a :class:`Coat` with one value per curve point; the others of ``_OWN_FIELDS`` have one
#: per hair, and the names and colours are the plan's, shared by every piece.
_POINT_FIELDS = ("points", "widths")
_SHARED_FIELDS = ("type_names", "type_colors", "region_names")
_OWN_FIELDS = tuple(name for name in Coat.__dataclass_fields__ if name not in _SHARED_FIELDS)
