"""The field stage: DEC operators, the Equation 1 solve and Whitney interpolation (SPEC §3).

``solve_field(mesh, constraints)`` is the stage's entry point; it returns a :class:`TangentField` that
the groom stage and the map baker sample with ``directions(mesh, triangle, barycentric)``.
"""

from .constraints import FieldConstraints
from .interpolate import TangentField, interpolate_field
from .solve import solve_field, solve_one_form

__all__ = ["FieldConstraints", "TangentField", "interpolate_field", "solve_field", "solve_one_form"]
