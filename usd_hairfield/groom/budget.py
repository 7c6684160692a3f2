"""How many hairs a request makes and whether they fit in memory — known before any sampling.

A coat is grown and written chunk by chunk (:data:`CHUNK_HAIRS` hairs a chunk, the freed heap
handed back after each), so what a process holds at its peak is, term by term (``P`` = mean curve
points per hair, :func:`.shapes.mean_points_per_hair`; the mouse preset drawn has ``P`` ≈ 5.4,
grown as streamlines ``P`` ≈ 11.7):

* the runtime: the interpreter, numpy, USD, a small mesh and its field, :data:`RUNTIME_BYTES`;
* the plan, for every hair: root triangle 4 + barycentric 24 + type 4 + region 4 = 36 bytes at
  most (int16 where the mesh's triangles, the types or the regions are few enough,
  :func:`.coat.narrow_index`; it goes once the last chunk has grown, but is there while any chunk
  grows);
* the hair layer being written, for every hair (it holds every chunk written until it is saved):
  points and widths 16·P + counts 4 + uniform primvars (type token 8, type id 4, face 4, triangle
  12, barycentric 12, direction 12, st 8) = 16·P + 64 bytes;
* one chunk's :class:`~.grown.Coat` (points 12·P + widths 4·P + counts 4 + type 4 + root
  triangle 8 + barycentric 24 + direction 12 + region 4 = 16·P + 56 bytes a hair; each of its
  blocks is copied into place as it comes, so no chunk is held twice) and
  :data:`CONVERT_HAIR_BYTES` a hair of the temporaries of converting it into the layer's arrays
  (the roots' corners gathered as int64);
* the growth's temporaries of the blocks grown at once (:data:`BLOCKS_AT_ONCE` blocks of
  :data:`GROW_BLOCK` hairs): the (segment, hair) grids and the streamlines' walk over the skin,
  :data:`BLOCK_BYTES_PER_SEGMENT` a segment;
* when any hair is a streamline, each block's clearance queries: up to
  :data:`.clearance.PAIRS_PER_BLOCK` (point, face) pairs at :data:`PAIR_BYTES` a pair.

Only the plan and the layer grow with the whole coat; the chunk and block terms are bounded by a
chunk's and a block's hairs; what the heap keeps between frees (freed blocks not yet handed back,
USD's own bookkeeping) is in the rounded-up chunk terms. Measured peaks against this estimate:
``benchmarks/RESULTS.md`` (issue 13 item 5). Not modelled: meshes far finer than their hairs (the
field solve and the skin tables grow with the triangles), and forked workers (``--jobs`` > 1:
each holds a chunk of its own).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BudgetError
from ..mesh.topology import TriMesh
from ..schema import tokens
from .clearance import PAIRS_PER_BLOCK
from .density import density_field
from .presets import HairType
from .shapes import GROW_BLOCK, mean_points_per_hair
from .request import CoatRequest

#: Hairs a chunk of the coat is grown and written in (``io.hair_prim.CHUNK_HAIRS``, which the tests
#: hold equal: the groom stage may not import ``io``).
CHUNK_HAIRS = 1_000_000
#: How many blocks of :data:`.shapes.GROW_BLOCK` hairs grow side by side (the threads of
#: ``pipeline.parallel.GROW_THREADS``, at most 2).
BLOCKS_AT_ONCE = 2
#: Bytes per hair of the plan (root triangle, barycentric, type, region).
PLAN_BYTES = 36
#: Bytes per hair of a :class:`~.grown.Coat` besides its points and widths (16·P).
COAT_HAIR_BYTES = 56
#: Bytes per hair of the temporaries of converting a chunk into the layer's arrays.
CONVERT_HAIR_BYTES = 48
#: Growth temporaries per segment of a hair of a block being grown.
BLOCK_BYTES_PER_SEGMENT = 150
#: Bytes of one (point, face) pair of a clearance query: indices, distances, vectors.
PAIR_BYTES = 48
#: The process before any hair: interpreter, numpy, USD, a small mesh and its field.
RUNTIME_BYTES = 160 << 20


@dataclass(frozen=True)
class MemoryEstimate:
    """The estimated peak of growing and writing a coat, term by term (bytes).

    Attributes
    ----------
    hairs : the coat's hairs.
    points_per_hair : mean curve points per hair (``P``).
    runtime, plan, layer, chunk, blocks, clearance : the terms of the module docstring.
    """

    hairs: int
    points_per_hair: float
    runtime: int
    plan: int
    layer: int
    chunk: int
    blocks: int
    clearance: int

    @property
    def total(self) -> int:
        """The estimated peak resident memory."""
        return self.runtime + self.plan + self.layer + self.chunk + self.blocks + self.clearance

    @property
    def per_hair(self) -> int:
        """Bytes that stay for every hair of the coat (plan and layer)."""
        return int(round((self.plan + self.layer) / max(self.hairs, 1)))


def chunk_bytes(points_per_hair: float) -> float:
    """Bytes of one hair of the chunk grown and converted: 16·P + :data:`COAT_HAIR_BYTES` +
    :data:`CONVERT_HAIR_BYTES`."""
    return 16.0 * points_per_hair + COAT_HAIR_BYTES + CONVERT_HAIR_BYTES


def layer_bytes(points_per_hair: float) -> float:
    """Bytes of one hair in the hair layer being written: 16·P + 64."""
    return 16.0 * points_per_hair + 64.0


def estimate_memory(n_hairs: int, types: tuple[HairType, ...], laid: np.ndarray | None = None,
                    chunk_hairs: int = CHUNK_HAIRS) -> MemoryEstimate:
    """The peak memory of growing and writing ``n_hairs`` of these types, chunk by chunk, the
    shares ``laid`` (T,) of each type grown as streamlines (none when None)."""
    n = max(int(n_hairs), 0)
    p = mean_points_per_hair(types, laid)
    chunk = min(n, int(chunk_hairs))
    block = min(chunk, BLOCKS_AT_ONCE * GROW_BLOCK)
    streamlines = n > 0 and laid is not None and bool(np.any(np.asarray(laid) > 0.0))
    return MemoryEstimate(
        hairs=n, points_per_hair=p, runtime=RUNTIME_BYTES, plan=PLAN_BYTES * n,
        layer=int(n * layer_bytes(p)), chunk=int(chunk * chunk_bytes(p)),
        blocks=int(block * max(p - 1.0, 0.0) * BLOCK_BYTES_PER_SEGMENT),
        clearance=BLOCKS_AT_ONCE * PAIRS_PER_BLOCK * PAIR_BYTES if streamlines else 0)


def bytes_per_hair(types: tuple[HairType, ...], laid: np.ndarray | None = None) -> int:
    """Bytes each hair of a coat holds to the end of the run (plan and layer: see the module
    docstring), the shares ``laid`` (T,) of each type grown as streamlines (none when None)."""
    return int(round(PLAN_BYTES + layer_bytes(mean_points_per_hair(types, laid))))


def estimate_hairs(mesh: TriMesh, request: CoatRequest) -> int:
    """The number of hairs the request makes: ``count``, or density × area in mm² (hard densities)."""
    if request.count > 0:
        return int(request.count)
    return int(round(density_field(mesh, request).expected_hairs))


def capped_hairs(n_hairs: int, request: CoatRequest) -> int:
    """The hairs a coat gets: ``n_hairs``, or ``request.max_hairs`` when it caps them (``--max-hairs``:
    the density is scaled down everywhere alike, the roots being drawn from its shape)."""
    return n_hairs if request.max_hairs is None else min(n_hairs, int(request.max_hairs))


def check_budget(n_hairs: int, request: CoatRequest, types: tuple[HairType, ...], laid=None) -> None:
    """Refuse a coat whose estimated peak (:func:`estimate_memory`) is above ``request.memory_budget``.

    ``laid`` bounds the share of each type's hairs grown as streamlines: (T,), or a function giving
    it (:func:`.coat.streamline_shares`, called only when the coat fits with none and not with all);
    without it every hair is one under gravity, none otherwise.

    Raises
    ------
    BudgetError
        One line: how many hairs, how much memory, and which attribute or flag sets the count.
    """
    if laid is None:
        laid = np.full(len(types), 1.0 if request.gravity > 0.0 and request.method == "field" else 0.0)
    elif callable(laid):
        fits = [estimate_memory(n_hairs, types, np.full(len(types), share)).total <= request.memory_budget
                for share in (0.0, 1.0)]
        laid = np.full(len(types), float(fits[1])) if fits[0] == fits[1] else laid()
    need = estimate_memory(n_hairs, types, laid)
    if need.total > request.memory_budget:
        raise BudgetError(
            f"the coat would have {n_hairs:,} hairs needing about {_gib(need.total)} ({need.per_hair} "
            f"bytes per hair, and {_gib(need.chunk + need.blocks + need.clearance)} for the chunk "
            f"being grown), over the memory budget of {_gib(request.memory_budget)}; set "
            f"{tokens.COUNT} or lower {tokens.DENSITY_PRIMVAR}, or cap it with usdhair process "
            f"--max-hairs N (or --count N)")


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / (1 << 30):.1f} GiB"
