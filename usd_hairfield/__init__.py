"""usd_hairfield: grow fur, hair and grass on USD meshes from constrained tangent vector fields."""
__version__ = "0.1.0"
