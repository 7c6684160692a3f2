"""UDIM tiles of a mesh's UVs (SPEC §13): which tile every face bakes into, and each tile's UVs.

Tile ``1001 + ⌊u⌋ + 10·⌊v⌋`` holds ``u`` in ``[⌊u⌋, ⌊u⌋ + 1)`` and ``v`` likewise, ten tiles to a row
(the Mari convention, which OIIO's ``<UDIM>`` pattern and USD's asset resolution follow). A face
belongs to the tile of its UV centroid (the mean of its face-vertex UVs); a face whose UVs leave
that tile straddles a border: it is baked into the centroid's tile all the same (the part beyond
the border is clipped there, as any UV outside the square is), and the caller warns about it.
Each tile's map is then an ordinary direction map (SPEC §6) of that tile's faces, their UVs moved
into the ``0..1`` square. A mesh whose faces all lie in tile 1001 is not a UDIM mesh: one map,
named as it always was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mesh.topology import TriMesh

FIRST_TILE = 1001
TILES_PER_ROW = 10
#: UV slack across a tile border before a face counts as leaving its tile (float32 UVs at ten
#: tiles are exact to about 1e-6).
BORDER_SLACK = 1e-5


@dataclass(frozen=True, eq=False)
class TileLayout:
    """The UDIM tile of every triangle of a mesh.

    Attributes
    ----------
    triangle_tile : (m,) int64 tile of every triangle (its face's), 0 where its face has no
        usable UVs or its centroid lies outside the tiles (``u`` outside ``0..10``, ``v < 0``).
    tiles : the tiles used, ascending.
    straddling : (k,) int64 authored faces whose UVs leave their centroid's tile.
    outside : (j,) int64 authored faces whose centroid lies outside the tiles (not baked).
    """

    triangle_tile: np.ndarray
    tiles: tuple[int, ...]
    straddling: np.ndarray
    outside: np.ndarray

    @property
    def is_udim(self) -> bool:
        """Whether the maps are one per tile (any tile but 1001 used)."""
        return self.tiles != (FIRST_TILE,)

    def tile_st(self, st: np.ndarray, tile: int) -> np.ndarray:
        """(m, 3, 2) the UVs of ``tile``'s triangles moved into the 0..1 square; NaN elsewhere
        (the rasteriser skips non-finite UVs)."""
        column, row = (tile - FIRST_TILE) % TILES_PER_ROW, (tile - FIRST_TILE) // TILES_PER_ROW
        mine = (self.triangle_tile == tile)[:, None, None]
        return np.where(mine, st - np.array([column, row], dtype=np.float64), np.nan)


def tile_number(u, v):
    """The UDIM tile of UVs (arrays or numbers), no range check."""
    return FIRST_TILE + np.floor(u).astype(np.int64) + TILES_PER_ROW * np.floor(v).astype(np.int64)


def tile_layout(mesh: TriMesh, st: np.ndarray) -> TileLayout:
    """The tile of every face (by its UV centroid) and the faces that straddle or leave the tiles.

    Parameters
    ----------
    mesh : TriMesh.
    st : (m, 3, 2) float array, the UV of every triangle corner.
    """
    n_faces = len(mesh.face_vertex_counts)
    face_of_corner = mesh.tri_face.repeat(3)
    corner_st = np.asarray(st, dtype=np.float64).reshape(-1, 2)
    finite = np.isfinite(corner_st).all(axis=1)
    face_of_corner, corner_st = face_of_corner[finite], corner_st[finite]
    # Each face-vertex once (fan triangles repeat corners): its first triangle corner.
    first = np.unique(mesh.tri_corner.reshape(-1)[finite], return_index=True)[1]
    owners = np.bincount(face_of_corner[first], minlength=n_faces)
    centroid = np.stack([np.bincount(face_of_corner[first], weights=corner_st[first, axis], minlength=n_faces)
                         for axis in range(2)], axis=1) / np.maximum(owners, 1)[:, None]
    low = np.floor(centroid)
    usable = owners > 0
    inside = usable & (low[:, 0] >= 0) & (low[:, 0] < TILES_PER_ROW) & (low[:, 1] >= 0)
    face_tile = np.where(inside, tile_number(centroid[:, 0], centroid[:, 1]), 0)
    leaves = ((corner_st < low[face_of_corner] - BORDER_SLACK)
              | (corner_st > low[face_of_corner] + 1.0 + BORDER_SLACK)).any(axis=1)
    straddling = np.unique(face_of_corner[leaves & inside[face_of_corner]])
    tiles = tuple(int(t) for t in np.unique(face_tile[inside]))
    return TileLayout(face_tile[mesh.tri_face], tiles, straddling, np.flatnonzero(usable & ~inside))


def faces_text(faces: np.ndarray, named: int = 5) -> str:
    """``3 faces (12, 40, 41)``: how a warning names faces, the first few of them."""
    shown = ", ".join(str(int(f)) for f in faces[:named]) + (", ..." if len(faces) > named else "")
    return f"{len(faces)} face{'s' if len(faces) != 1 else ''} ({shown})"
