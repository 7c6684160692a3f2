"""How many hairs a request makes and whether they fit in memory — known before any sampling.

Bytes per hair (``P`` = mean curve points per hair; the mouse preset has ``P`` ≈ 5.6, 343 bytes):

* the plan: root triangle 8 + barycentric 24 + type 4 + region 4 = 40;
* the :class:`~.coat.Coat`: points 12·P + widths 4·P + counts 4 + type 4 + root triangle 8 +
  barycentric 24 + direction 12 + region 4 = 16·P + 56;
* the USD layer the coat is written into holds another copy: points and widths 16·P + counts 4 +
  uniform primvars (type token 8, type id 4, face 4, triangle 12, barycentric 12, direction 12,
  st 8) = 16·P + 64.

Streamlines (long hair, :mod:`.streamlines`) have at least 10 segments: ``P`` counts them by an upper
bound of their share per type. Growing one chunk needs about 150 bytes per segment on top, for the
chunk only.
"""

from __future__ import annotations

import numpy as np

from ..errors import BudgetError
from ..mesh.topology import TriMesh
from ..schema import tokens
from .density import density_field
from .presets import HairType
from .shapes import mean_points_per_hair
from .request import CoatRequest


def bytes_per_hair(types: tuple[HairType, ...], laid: np.ndarray | None = None) -> int:
    """Estimated bytes each hair of a whole coat holds at once (see the module docstring), the
    shares ``laid`` (T,) of each type grown as streamlines (none when None)."""
    return int(round(32.0 * mean_points_per_hair(types, laid) + 164.0))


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
    """Refuse a coat above ``request.memory_budget``.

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
        fits = [n_hairs * bytes_per_hair(types, np.full(len(types), share)) <= request.memory_budget
                for share in (0.0, 1.0)]
        laid = np.full(len(types), float(fits[1])) if fits[0] == fits[1] else laid()
    per_hair = bytes_per_hair(types, laid)
    need = n_hairs * per_hair
    if need > request.memory_budget:
        raise BudgetError(
            f"the coat would have {n_hairs:,} hairs needing about {_gib(need)} ({per_hair} bytes per "
            f"hair), over the memory budget of {_gib(request.memory_budget)}; set {tokens.COUNT} or "
            f"lower {tokens.DENSITY_PRIMVAR}, or cap it with usdhair process --max-hairs N "
            f"(or --count N)")


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / (1 << 30):.1f} GiB"
