"""Blender's side of the side-by-side: the mouse mesh, a hair particle system, a USD export.

Run as a whole process with an interpreter that has ``bpy`` (a benchmark-only extra)::

    python benchmarks/blender_hair.py MESH.usda HAIRS OUT.usdc

It imports the asset's mesh with Blender's USD importer, adds a hair particle system of ``HAIRS``
hairs (Blender's default hair: 5 points per hair) and exports the scene with the hair to ``OUT``.
"""

import sys

import bpy


def main(mesh_path: str, hairs: int, out_path: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=mesh_path)
    body = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    bpy.context.view_layer.objects.active = body
    body.modifiers.new("hair", "PARTICLE_SYSTEM")
    settings = body.particle_systems[0].settings
    settings.type = "HAIR"
    settings.count = hairs
    settings.hair_length = 0.1
    bpy.context.view_layer.update()
    bpy.ops.wm.usd_export(filepath=out_path, export_hair=True, export_materials=False)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
