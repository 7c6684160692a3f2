"""Run inside Blender's Python (``bpy``): import a USD file with the importer's defaults and print,
as one JSON line, every curves object's name and number of curves."""

import json
import sys

import bpy


def main(path: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=path)
    curves = {obj.name: len(obj.data.curves) for obj in bpy.data.objects if obj.type == "CURVES"}
    print("CURVES " + json.dumps(curves))


if __name__ == "__main__":
    main(sys.argv[-1])
