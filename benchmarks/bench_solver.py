"""Time the field stage (operators + Equation 1 + Whitney interpolation) on a subdivided icosphere.

Usage: ``python benchmarks/bench_solver.py [--level 8] [--hairs 224339] [--vortex] [--edges]
[--direct] [--jacobi]``. Level 8 has 1,310,720 triangles. A source sits at the north pole and a sink
at the south pole; with ``--vortex`` a counter-clockwise vortex on the equator is added (the split
path's face solve); with ``--edges`` a zonal line of "along" edges (W = 10) circles the equator (the
CG path); ``--direct`` times the reference SuperLU solve too (small levels only), ``--jacobi`` a
Jacobi-preconditioned CG of Equation 1 from the same start, the edge CG's predecessor.

The solver's thresholds (``usd_hairfield/field/solve.py``) and tolerances (``field/edge_cg.py``) were
set from these runs (figures: ``benchmarks/RESULTS.md``): the direct solve against the edge CG,
``--edges --direct`` at the levels around ``DIRECT_MAX_EDGES_WITH_EDGE_CONSTRAINTS``; the CG's
tolerances, ``--edges`` at levels 6–8; the edge CG against its predecessor, ``--edges --jacobi``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from meshes import equator_edges, icosphere_arrays  # noqa: E402
from usd_hairfield.field import FieldConstraints, interpolate_field, solve_one_form  # noqa: E402
from usd_hairfield.mesh.topology import build_trimesh  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--level", type=int, default=8)
    parser.add_argument("--hairs", type=int, default=224_339)
    parser.add_argument("--vortex", action="store_true")
    parser.add_argument("--edges", action="store_true")
    parser.add_argument("--direct", action="store_true")
    parser.add_argument("--jacobi", action="store_true")
    args = parser.parse_args()

    start = time.perf_counter()
    points, faces = icosphere_arrays(args.level)
    mesh = build_trimesh(points, np.full(len(faces), 3), faces.ravel())
    print(f"mesh: {mesh.n_points} points, {mesh.n_edges} edges, {len(mesh.triangles)} triangles "
          f"({time.perf_counter() - start:.2f} s to build)")

    constraints = FieldConstraints.none(mesh.n_points, len(mesh.triangles), mesh.n_edges)
    constraints.vertex[np.argmax(points[:, 2])] = -1.0
    constraints.vertex[np.argmin(points[:, 2])] = 1.0
    if args.vortex:
        centroid = points[faces].mean(axis=1)
        constraints.triangle[np.argmax(centroid[:, 0])] = 1.0

    if args.edges:
        _equator_line(mesh, constraints)
    methods = ["cg" if args.edges else "split"] + ["direct"] * args.direct + ["jacobi"] * args.jacobi
    for method in methods:
        start = time.perf_counter()
        if method == "jacobi":
            one_form, unconstrained = _jacobi_cg(mesh, constraints), ()
        else:
            one_form, unconstrained = solve_one_form(mesh, constraints, method=method)
        solved = time.perf_counter()
        field = interpolate_field(mesh, one_form, unconstrained)
        interpolated = time.perf_counter()
        rng = np.random.default_rng(0)
        triangle = rng.integers(0, len(mesh.triangles), args.hairs)
        directions = field.directions(mesh, triangle, rng.dirichlet((1.0, 1.0, 1.0), args.hairs))
        sampled = time.perf_counter()
        assert np.isfinite(directions).all()
        print(f"{method:>6}: operators + solve {solved - start:6.2f} s, interpolation "
              f"{interpolated - solved:5.2f} s, {args.hairs} directions {sampled - interpolated:5.2f} s, "
              f"field stage total {sampled - start:6.2f} s")
    return 0


def _equator_line(mesh, constraints) -> None:
    """W = 10 on the edges along the equator (within 0.6 edge lengths of it), +1 eastwards."""
    on, eastwards = equator_edges(mesh.points, mesh.edges, up=2)
    constraints.edge_weight[on] = 10.0
    constraints.edge_value[on] = np.where(eastwards, 1.0, -1.0)[on]
    print(f"{on.sum()} edge constraints on the equator")


def _jacobi_cg(mesh, constraints) -> np.ndarray:
    from scipy.sparse.linalg import LinearOperator, cg

    from usd_hairfield.field import edge_cg, equation1

    A, rhs = equation1.assemble(mesh, constraints)
    diagonal = A.diagonal()
    start = solve_one_form(mesh, constraints, method="split")[0]
    x, info = cg(A, rhs, x0=start, rtol=edge_cg.EDGE_CG_RTOL,
                 maxiter=20_000, M=LinearOperator(A.shape, matvec=lambda r: r / diagonal, dtype=np.float64))
    return x


if __name__ == "__main__":
    sys.exit(main())
