"""Blender's current hair beside ours: a Curves object grown by the bundled "Generate Hair Curves".

Run as a whole process with an interpreter that has ``bpy`` (a benchmark-only extra)::

    python benchmarks/blender_curves.py MESH.usda HAIRS OUT.usdc

It imports the asset's mesh with Blender's USD importer, adds a hair Curves object on it whose
geometry-nodes modifier is the "Generate Hair Curves" group of the procedural hair assets that ship
inside bpy (``datafiles/assets/nodes/procedural_hair_node_assets.blend``), with random distribution at
the density that gives ``HAIRS`` hairs and 5 control points per hair (as ours and Blender's particle
hair), and exports the evaluated scene to ``OUT``. It prints the hair count and each stage's seconds
(``start``, ``import``, ``grow``, ``export``) as JSON on its last line.
"""

import json
import os
import sys
import time

BEGIN = time.perf_counter()

import bpy  # noqa: E402

ASSETS = ("assets", "nodes", "procedural_hair_node_assets.blend")
GROUP = "Generate Hair Curves"


def main(mesh_path: str, hairs: int, out_path: str) -> None:
    stages = {"start": time.perf_counter() - BEGIN}
    clock = time.perf_counter()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=mesh_path)
    body = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    stages["import"], clock = time.perf_counter() - clock, time.perf_counter()

    with bpy.data.libraries.load(os.path.join(bpy.utils.system_resource("DATAFILES"), *ASSETS)) as (_, into):
        into.node_groups = [GROUP]
    group = bpy.data.node_groups[GROUP]
    hair = bpy.data.objects.new("hair", bpy.data.hair_curves.new("hair"))
    bpy.context.scene.collection.objects.link(hair)
    hair.parent = body
    hair.data.surface = body
    modifier = hair.modifiers.new("generate", "NODES")
    modifier.node_group = group
    inputs = {item.name: item.identifier for item in group.interface.items_tree
              if item.item_type == "SOCKET" and item.in_out == "INPUT"}
    body_area = sum(polygon.area for polygon in body.data.polygons)          # the surface's own units
    modifier[inputs["Surface"]] = body
    modifier[inputs["Density"]] = hairs / body_area
    modifier[inputs["Control Points"]] = 5
    modifier[inputs["Hair Length"]] = 0.1
    bpy.context.view_layer.update()
    evaluated = hair.evaluated_get(bpy.context.evaluated_depsgraph_get())
    count = len(evaluated.data.curves)
    stages["grow"], clock = time.perf_counter() - clock, time.perf_counter()

    bpy.ops.wm.usd_export(filepath=out_path, export_hair=True, export_materials=False)
    stages["export"] = time.perf_counter() - clock
    print(json.dumps({"hairs": count, **stages}))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
