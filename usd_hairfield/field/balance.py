"""Closed pieces whose constraints do not balance (SPEC §12).

On a closed surface the divergence of a tangent field integrates to zero, and so does its curl: as
much flows into the sinks as out of the sources, and the vortices' circulations cancel. Equation 1
removes the excess by spreading its opposite over the whole piece (the area-weighted mean, see
:mod:`.equation1`), so an unpaired sink drains the piece evenly and an unpaired vortex turns all of
it — the "one big whorl" a groomer did not ask for. These findings say so, naming the piece.
"""

from __future__ import annotations

import numpy as np

from ..mesh.topology import TriMesh, closed_components
from .constraints import FieldConstraints

#: An excess below this fraction of the piece's total strength (|sources| + |sinks|, or the
#: vortices' |circulations|) is rounding (float32 primvars), not a mistake.
TOLERANCE = 1e-4


def imbalance_messages(mesh: TriMesh, constraints: FieldConstraints) -> list[str]:
    """One message per closed piece whose sources and sinks, or vortices, do not balance.

    A piece is named by its id and first point (which a user can find in a DCC); the excess is the
    net strength: > 0 sinks (or counter-clockwise vortices) exceed the rest.
    """
    k = mesh.n_components
    closed = closed_components(mesh)
    vertex = np.asarray(constraints.vertex, dtype=np.float64)
    triangle = np.asarray(constraints.triangle, dtype=np.float64)
    kinds = (("sources and sinks", "sinks", "sources", mesh.vertex_component, vertex),
             ("vortices", "counter-clockwise vortices", "clockwise vortices", mesh.triangle_component, triangle))
    messages = []
    for what, positive, negative, component, values in kinds:
        net = np.bincount(component, weights=values, minlength=k)
        total = np.bincount(component, weights=np.abs(values), minlength=k)
        for piece in np.flatnonzero(closed & (np.abs(net) > TOLERANCE * total)):   # the few bad pieces
            first_point = int(np.argmax(mesh.vertex_component == piece))
            messages.append(
                f"the {what} of closed piece #{piece} (point {first_point}) do not balance: an excess of "
                f"{net[piece]:+.4g} ({positive if net[piece] > 0 else negative} exceed the rest), which "
                f"the field spreads over the whole piece; add the opposite constraint")
    return messages
