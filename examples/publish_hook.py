"""An asset-publish hook: refuse a groomed asset with validation errors, else grow its hair.

A studio publish pipeline calls this (or copies its ``main``) when an artist publishes an asset::

    python examples/publish_hook.py asset.usda [-o out/asset.hair.usdc] [--bake-maps]

It runs every usd_hairfield validator and USD's own ones. Errors refuse the publish (exit 1) and are
listed one per line with their prim on stdout, where the publish tool shows them to the artist;
warnings are listed too but do not block. A clean asset is processed: the hair layer and the groomed
layer are written beside it and their paths printed. Unreadable input and problems found while
growing (a coat over the memory budget, say) exit 2 with one line on stderr.
"""

import argparse
import sys
from pathlib import Path

if __name__ == "__main__" and __package__ is None:  # run as a script from a checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import usd_hairfield  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("asset", help="the asset to publish (any USD format; never modified)")
    parser.add_argument("-o", "--output", help="the hair layer to write (default: beside the asset)")
    parser.add_argument("--bake-maps", action="store_true", help="also bake direction maps")
    args = parser.parse_args(argv)

    try:
        problems = usd_hairfield.validate(args.asset)
        for problem in problems:
            print(problem)
        errors = [p for p in problems if p.is_error]
        if errors:
            print(f"publish refused: {len(errors)} error(s) in {args.asset}")
            return 1
        result = usd_hairfield.process(args.asset, args.output, bake_maps=args.bake_maps)
    except usd_hairfield.HairFieldError as exc:
        print(f"publish failed: {exc}", file=sys.stderr)
        return 2
    for mesh in result.meshes:
        print(f"{mesh.mesh_path}: {mesh.hairs:,} hairs -> {mesh.hair_path}")
    print(f"wrote {result.hair_layer}")
    print(f"wrote {result.groomed_layer}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
