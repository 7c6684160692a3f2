"""Bake time of a direction map: 2048² texels from the solved field of a ~10k-triangle mesh (issue #5).

Run from the repository root::

    python benchmarks/bench_maps.py [--resolution 2048] [--repeat 3]

The mesh is a 100 × 50 torus (10,000 triangles) cut into two UV islands, one of them mirrored (the
layout of ``tests/test_maps.py``), with a source and a sink solved by the field stage. Prints the best
of ``--repeat`` runs for the raster (rasterise + field + push-pull dilation) and for each file written.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from test_maps import _torus_with_atlas  # noqa: E402
from usd_hairfield.field import FieldConstraints, solve_field  # noqa: E402
from usd_hairfield.io.maps import bake_direction_map, direction_map_pixels  # noqa: E402


def best_of(repeat: int, run) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--resolution", type=int, default=2048)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    mesh, st, _ = _torus_with_atlas(100, 50)
    constraints = FieldConstraints.none(mesh.n_points, len(mesh.triangles), mesh.n_edges)
    constraints.vertex[[0, mesh.n_points // 2]] = [-1.0, 1.0]
    start = time.perf_counter()
    field = solve_field(mesh, constraints)
    print(f"mesh: {len(mesh.triangles)} triangles; field solve {time.perf_counter() - start:.2f} s")

    res, repeat = args.resolution, args.repeat
    print(f"raster {res}²: {best_of(repeat, lambda: direction_map_pixels(mesh, st, field, res)):.2f} s")
    with tempfile.TemporaryDirectory() as folder:
        for name, make_tx in (("map.exr", False), ("map.png", False), ("map.exr", True)):
            path = Path(folder) / name
            seconds = best_of(repeat, lambda: bake_direction_map(mesh, st, field, path, resolution=res,
                                                                 make_tx=make_tx))
            size = path.stat().st_size / 1e6
            print(f"bake {name}{' + .tx' if make_tx else ''}: {seconds:.2f} s ({size:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
