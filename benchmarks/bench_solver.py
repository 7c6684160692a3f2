"""Time the field stage (operators + Equation 1 + Whitney interpolation) on a subdivided icosphere.

Usage: ``python benchmarks/bench_solver.py [--level 8] [--hairs 224339] [--vortex] [--edges]
[--direct] [--jacobi] [--shape NAME]``. Level 8 has 1,310,720 triangles. A source sits at the north
pole and a sink at the south pole; with ``--vortex`` a counter-clockwise vortex on the equator is added
(the split path's face solve); with ``--edges`` a zonal line of "along" edges (W = 10) circles the
equator (the CG path); ``--direct`` times the reference SuperLU solve too (small levels only),
``--jacobi`` a Jacobi-preconditioned CG of Equation 1 from the same start, the edge CG's predecessor.

``--shape`` swaps the icosphere for surfaces that lie close to themselves, each beside its far-apart
twin (the multigrid's aggregation, issue 16): ``shells`` (two level-``level`` icospheres 0.3 % apart)
and ``shells-apart``; ``folded`` (a sheet of ``2·2^(level+1) × 2^(level+1)`` quads folded in half, its
halves 0.3 % apart) and ``flat``; ``plate`` (a closed square plate 0.3 % thick, ``2^(level+1)`` quads a
side) and ``thick-plate`` (half as thick as wide). Each of their pieces gets a source at its first point
and a sink at its last, and ``--vortex`` a vortex on its first triangle.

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

from meshes import equator_edges, folded_sheet, icosphere_arrays, thin_plate, two_shells  # noqa: E402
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
    parser.add_argument("--shape", choices=("sphere",) + tuple(SHAPES), default="sphere")
    args = parser.parse_args()

    start = time.perf_counter()
    if args.shape == "sphere":
        points, faces = icosphere_arrays(args.level)
        mesh = build_trimesh(points, np.full(len(faces), 3), faces.ravel())
    else:
        mesh = SHAPES[args.shape](args.level)
    print(f"mesh: {mesh.n_points} points, {mesh.n_edges} edges, {len(mesh.triangles)} triangles "
          f"({time.perf_counter() - start:.2f} s to build)")

    constraints = FieldConstraints.none(mesh.n_points, len(mesh.triangles), mesh.n_edges)
    if args.shape == "sphere":
        constraints.vertex[np.argmax(points[:, 2])] = -1.0
        constraints.vertex[np.argmin(points[:, 2])] = 1.0
        if args.vortex:
            centroid = points[faces].mean(axis=1)
            constraints.triangle[np.argmax(centroid[:, 0])] = 1.0
    else:
        _per_piece(mesh, constraints, args.vortex)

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


#: The close surfaces and their far-apart twins, by ``--shape`` name: level → mesh.
SHAPES = {
    "shells": lambda level: two_shells(level),
    "shells-apart": lambda level: two_shells(level, apart=True),
    "folded": lambda level: folded_sheet(2 ** (level + 1)),
    "flat": lambda level: folded_sheet(2 ** (level + 1), folded=False),
    "plate": lambda level: thin_plate(2 ** (level + 1)),
    "thick-plate": lambda level: thin_plate(2 ** (level + 1), thickness=0.5),
}


def _per_piece(mesh, constraints, vortex: bool) -> None:
    """A source at each piece's first point, a sink at its last, a vortex on its first triangle."""
    pieces = mesh.vertex_component
    first = np.unique(pieces, return_index=True)[1]
    last = mesh.n_points - 1 - np.unique(pieces[::-1], return_index=True)[1]
    constraints.vertex[first], constraints.vertex[last] = -1.0, 1.0
    if vortex:
        constraints.triangle[np.unique(pieces[mesh.triangles[:, 0]], return_index=True)[1]] = 1.0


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
