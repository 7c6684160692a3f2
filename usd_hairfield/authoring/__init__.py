"""Authoring the hair field schemas from Python, so nobody computes face-corner indices by hand.

Every ``set_*`` function replaces what was there (the constraints of one kind are set as a whole) and
applies ``HairFieldAPI`` to the mesh if it is not applied yet. Every ``get_*`` function reads through
the pipeline's own reader (``mesh.read``), so it returns what the pipeline will see: indexed primvars
flattened, zeros where nothing is authored. Every value is checked against its rule
(``schema.rules``) before anything is written, so what authoring writes is what validation and
processing accept, and a refusal reads the same in all three.

The user-facing floor: it may import the stages below it (mesh, field, schema); nothing imports it.
"""

from .combs import add_comb
from .constraints import (get_edge_constraints, get_face_constraints, get_vertex_constraints,
                          set_edge_constraints, set_face_constraints, set_vertex_constraints)
from .hair_types import set_hair_type
from .positions import edge_path, nearest_face, nearest_vertex
from .regions import add_region
from .settings import apply_hair_field

__all__ = ["apply_hair_field", "set_vertex_constraints", "get_vertex_constraints",
           "set_face_constraints", "get_face_constraints", "set_edge_constraints",
           "get_edge_constraints", "add_region", "set_hair_type", "nearest_vertex", "nearest_face",
           "edge_path", "add_comb"]
