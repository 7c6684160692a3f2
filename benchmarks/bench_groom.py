"""Speed and memory of the groom stage: hairs per second and bytes per hair.

Run from the repository root: ``python benchmarks/bench_groom.py [--hairs N] [--chunk N]``.
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from meshes import icosphere  # noqa: E402
from test_groom_coat import AxisField  # noqa: E402  (the stand-in tangent field of the tests)
from usd_hairfield.groom import CoatRequest, bytes_per_hair, grow_chunk, plan_coat  # noqa: E402


def nbytes(obj) -> int:
    return sum(v.nbytes for v in vars(obj).values() if isinstance(v, np.ndarray))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--hairs", type=int, default=1_000_000)
    parser.add_argument("--chunk", type=int, default=250_000)
    parser.add_argument("--method", default="field", choices=("field", "wind"))
    args = parser.parse_args()

    mesh = icosphere(4)                                   # 5,120 triangles
    field = AxisField(mesh)
    request = CoatRequest(count=args.hairs, method=args.method, seed=1)

    tracemalloc.start()
    t0 = time.perf_counter()
    plan = plan_coat(mesh, field, request)
    t1 = time.perf_counter()
    _, plan_peak = tracemalloc.get_traced_memory()
    tracemalloc.reset_peak()
    coat_bytes = points = 0
    for start in range(0, plan.n_hairs, args.chunk):
        coat = grow_chunk(mesh, field, plan, start, start + args.chunk)
        coat_bytes += nbytes(coat)
        points += len(coat.points)
        del coat
    t2 = time.perf_counter()
    _, grow_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    h = plan.n_hairs
    print(f"{h:,} hairs ({args.method}), {points / h:.2f} points per hair, chunks of {args.chunk:,}")
    print(f"plan  {t1 - t0:6.2f} s  {h / (t1 - t0):12,.0f} hairs/s  peak {plan_peak / h:6.0f} B/hair")
    print(f"grow  {t2 - t1:6.2f} s  {h / (t2 - t1):12,.0f} hairs/s  peak {grow_peak / args.chunk:6.0f} "
          f"B/hair of a chunk")
    print(f"total {t2 - t0:6.2f} s  {h / (t2 - t0):12,.0f} hairs/s")
    print(f"kept: plan {nbytes(plan) / h:.0f} B/hair, coat {coat_bytes / h:.0f} B/hair; "
          f"budget estimate {bytes_per_hair(plan.types)} B/hair")
    return 0


if __name__ == "__main__":
    sys.exit(main())
