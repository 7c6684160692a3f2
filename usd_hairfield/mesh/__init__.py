"""Mesh stage: a USD mesh → a triangle mesh with constraints, as plain arrays."""
from .topology import TriMesh, build_trimesh  # noqa: F401
