"""What a compiled loop would buy: the exact crossing test of one block of straight hairs, as numpy
runs it (``groom.crossing.crossing_hairs``) and, where numba is installed, as one loop per hair.

Run from the repository root: ``python benchmarks/bench_compiled_crossing.py [--hairs N]``. The first
block (up to 65,536 hairs) of a mouse coat of ``N`` hairs is drawn the way the pipeline draws it;
the test's inputs are taken from that call, then both versions run on them. The loop tests every
face its root's triangle lists, by the face's box and then segment by segment, with the same margins
(no runs, no groups), and must give the same answers. numba is not a dependency of usd_hairfield
(``pip install numba`` to compare); without it only the numpy figure is printed.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import MOUSE, with_count  # noqa: E402
from usd_hairfield.groom import crossing, streamlines  # noqa: E402
from usd_hairfield.groom.coat import grow_chunk  # noqa: E402
from usd_hairfield.io import layers  # noqa: E402
from usd_hairfield.pipeline.jobs import groomable_meshes, read_job, solve_job  # noqa: E402
from usd_hairfield.pipeline.options import ProcessOptions  # noqa: E402

REPEAT = 7


def first_block(hairs: int) -> tuple:
    """``(faces, xyz, tri)`` of the first crossing test of a mouse coat of ``hairs`` hairs."""
    with tempfile.TemporaryDirectory() as folder:
        path = with_count(MOUSE, hairs, Path(folder) / "mouse.usda")
        stage, _ = layers.authoring_stage(layers.open_input(path))
        job = read_job(next(iter(groomable_meshes(stage, path))), ProcessOptions())
    solved = solve_job(job)
    seen: list = []
    test = streamlines.crossing_hairs

    def watched(faces, xyz, tri, *rest):
        if not seen:
            seen.append((faces, xyz.copy(), tri.copy()))
        return test(faces, xyz, tri, *rest)

    streamlines.crossing_hairs = watched
    try:
        grow_chunk(job.source.mesh, solved.tangent_field, solved.plan, 0, min(hairs, 65_536))
    finally:
        streamlines.crossing_hairs = test
    return seen[0]


def timed(function, *args) -> tuple[float, object]:
    """``(median seconds of REPEAT calls, the last result)``."""
    times, result = [], None
    for _ in range(REPEAT):
        begin = time.perf_counter()
        result = function(*args)
        times.append(time.perf_counter() - begin)
    return statistics.median(times), result


def compiled_test():
    """``(the per-hair loop compiled by numba, seconds numba took to import)``, or None without numba
    (the loop compiles on its first call)."""
    begin = time.perf_counter()
    try:
        import numba
    except ImportError:
        return None
    imported = time.perf_counter() - begin
    margin = crossing.MARGIN

    @numba.njit
    def crosses(xyz, tri, skip, origin, normal, dual1, dual2, size, level, first, face, box):
        n, k = xyz.shape[1], xyz.shape[2]
        out = np.zeros(k, np.bool_)
        for h in range(k):
            if skip[h]:
                continue
            x0 = x1 = xyz[0, 0, h]
            y0 = y1 = xyz[1, 0, h]
            z0 = z1 = xyz[2, 0, h]
            for j in range(1, n):
                x0, x1 = min(x0, xyz[0, j, h]), max(x1, xyz[0, j, h])
                y0, y1 = min(y0, xyz[1, j, h]), max(y1, xyz[1, j, h])
                z0, z1 = min(z0, xyz[2, j, h]), max(z1, xyz[2, j, h])
            for entry in range(first[tri[h]], first[tri[h] + 1]):
                f = face[entry]
                if (x0 > box[3, f] or x1 < box[0, f] or y0 > box[4, f] or y1 < box[1, f]
                        or z0 > box[5, f] or z1 < box[2, f]):
                    continue
                touch = margin * size[f]
                nx, ny, nz, offset = normal[f, 0], normal[f, 1], normal[f, 2], level[f]
                before = xyz[0, 0, h] * nx + xyz[1, 0, h] * ny + xyz[2, 0, h] * nz - offset
                for j in range(1, n):
                    after = xyz[0, j, h] * nx + xyz[1, j, h] * ny + xyz[2, j, h] * nz - offset
                    if min(before, after) <= touch and max(before, after) >= -touch:
                        span = before - after
                        share = min(max(before / span, 0.0), 1.0) if abs(span) > 0.0 else 0.0
                        qx = xyz[0, j - 1, h] + share * (xyz[0, j, h] - xyz[0, j - 1, h]) - origin[f, 0]
                        qy = xyz[1, j - 1, h] + share * (xyz[1, j, h] - xyz[1, j - 1, h]) - origin[f, 1]
                        qz = xyz[2, j - 1, h] + share * (xyz[2, j, h] - xyz[2, j - 1, h]) - origin[f, 2]
                        b1 = qx * dual1[f, 0] + qy * dual1[f, 1] + qz * dual1[f, 2]
                        b2 = qx * dual2[f, 0] + qy * dual2[f, 1] + qz * dual2[f, 2]
                        if b1 >= -margin and b2 >= -margin and b1 + b2 <= 1.0 + margin:
                            out[h] = True
                            break
                    before = after
                if out[h]:
                    break
        return out

    return crosses, imported


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hairs", type=int, default=1_000_000)
    args = parser.parse_args()
    faces, xyz, tri = first_block(args.hairs)
    seconds, (crosses, dips) = timed(crossing.crossing_hairs, faces, xyz, tri)
    print(f"{xyz.shape[2]:,} straight hairs of {xyz.shape[1]} points, {int(crosses.sum())} crossing, "
          f"{int(dips.sum())} dipping; their triangles list {faces.listed(tri).mean():.1f} faces each")
    print(f"numpy crossing_hairs    {1000 * seconds:7.2f} ms")
    compiled = compiled_test()
    if compiled is None:
        print("numba is not installed: no compiled figure")
        return 0
    function, imported = compiled
    inputs = (xyz, tri.astype(np.int64), dips, faces.origin, faces.normal, faces.dual1, faces.dual2,
              faces.size, faces.level, faces.first.astype(np.int64), faces.face.astype(np.int64), faces.box32)
    begin = time.perf_counter()
    function(*inputs)
    compile_seconds = time.perf_counter() - begin
    loop_seconds, answers = timed(function, *inputs)
    same = bool(np.array_equal(answers, crosses))
    print(f"compiled loop (numba)   {1000 * loop_seconds:7.2f} ms   {seconds / loop_seconds:.1f}x, "
          f"the same answers: {same}")
    print(f"numba's import {imported:.2f} s, the loop's compilation {compile_seconds:.2f} s (once per process "
          f"unless cached)")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
