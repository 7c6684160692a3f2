"""Long hair on a convex piece of skin on its own needs no last pass (SPEC §9, the fine-mesh growth):
the certificate tells such pieces from folds, dents, open sheets and nearby skin, and the hairs it
sends past the pass lie outside with their clearance."""

import numpy as np

from meshes import folded_sheet, grid_plane, icosphere, torus, two_shells
from test_groom_longfur import _coat, _meridian
from usd_hairfield.groom import streamlines
from usd_hairfield.groom.convex import convex_components, convex_triangles
from usd_hairfield.mesh.geometry import triangle_normals
from usd_hairfield.mesh.topology import build_trimesh


def _dented(level=4, depth=0.9):
    """An icosphere with one point pushed in to ``depth`` radii: a shallow pit, valleys around it."""
    mesh = icosphere(level, 1.0)
    points = mesh.points.copy()
    points[0] *= depth
    return build_trimesh(points, np.full(len(mesh.triangles), 3), mesh.triangles.ravel())


def test_convex_pieces_alone_are_told_from_folds_dents_open_sheets_and_neighbours():
    assert convex_components(icosphere(4)).tolist() == [True]
    assert convex_components(_dented()).tolist() == [False]
    assert not convex_components(torus()).any()
    assert not convex_components(grid_plane()).any()               # open: hair may reach its back
    assert not convex_components(folded_sheet(16)).any()
    # Nested shells: the inner ball is convex, the lining (wound inwards) is not; the ball is not
    # alone while the lining is within twice the reach of it, and is once that is 3 radii away.
    shells = two_shells(3)
    inner = shells.triangle_component == shells.vertex_component[0]
    assert convex_components(shells)[shells.triangle_component].tolist() == inner.tolist()
    assert not convex_triangles(shells, 0.1).any()
    apart = two_shells(3, apart=True)
    assert convex_triangles(apart, 0.1).tolist() == inner.tolist()
    assert not convex_triangles(apart, 0.6).any()                 # 1.2 reaches over the 1.0 gap


def _passed(monkeypatch):
    """Hairs handed to the last pass, counted, the pass itself left in place."""
    seen = []
    keep_outside, keep_runs_outside = streamlines.keep_outside, streamlines.keep_runs_outside

    def lines(grid, points, clearance):
        seen.append(len(points))
        return keep_outside(grid, points, clearance)

    def runs(grid, points, start, counts, clearance):
        seen.append(len(start))
        keep_runs_outside(grid, points, start, counts, clearance)

    monkeypatch.setattr(streamlines, "keep_outside", lines)
    monkeypatch.setattr(streamlines, "keep_runs_outside", runs)
    return seen


def test_long_hair_on_a_sphere_skips_the_pass_and_lies_outside_with_its_clearance(monkeypatch):
    mesh = icosphere(4, 1.0)
    seen = _passed(monkeypatch)
    coat = _coat(mesh, _meridian, 1.5, count=400)
    assert sum(seen) == 0
    # Outside the polygonal sphere by at least the hair's radius: a point's distance from a convex
    # body is at least its greatest height over the body's face planes.
    roots = np.cumsum(coat.curve_vertex_counts) - coat.curve_vertex_counts
    radius = np.repeat(0.5 * coat.widths[roots], coat.curve_vertex_counts).astype(np.float64)
    free = np.setdiff1d(np.arange(len(coat.points)), roots)
    p = coat.points[free].astype(np.float64)
    corner = mesh.points[mesh.triangles[:, 0]]
    height = (p @ triangle_normals(mesh).T - np.einsum("ij,ij->i", corner, triangle_normals(mesh))).max(axis=1)
    assert np.all(height >= radius[free] * (1 - 1e-4))


def test_long_hair_on_a_dented_sphere_goes_through_the_pass(monkeypatch):
    seen = _passed(monkeypatch)
    _coat(_dented(), _meridian, 1.5, count=400)
    assert sum(seen) > 300


def test_many_pieces_are_told_alone_block_by_block(monkeypatch):
    # Sixty-four small spheres on a grid: those farther apart than twice the reach are alone, the
    # close pair is not, the same when the boxes are compared a few rows at a time.
    from usd_hairfield.groom import convex

    ball = icosphere(1, radius=0.2)
    offsets = [(3.0 * i, 3.0 * j, 0.0) for i in range(8) for j in range(8)] + [(0.5, 0.0, 0.0)]
    mesh = build_trimesh(np.concatenate([ball.points + o for o in offsets]),
                         np.full(len(offsets) * len(ball.triangles), 3),
                         np.concatenate([ball.triangles + k * len(ball.points) for k in range(len(offsets))]).ravel())
    whole = convex_triangles(mesh, 0.5)
    monkeypatch.setattr(convex, "BOXES_PER_BLOCK", 100)
    convex._CONVEX = convex.PerObject()
    blocked = convex_triangles(mesh, 0.5)
    np.testing.assert_array_equal(whole, blocked)
    piece = mesh.triangle_component
    assert not whole[piece == piece[0]].any() and not whole[piece == piece[-1]].any()
    assert whole[piece == piece[len(ball.triangles)]].all()
