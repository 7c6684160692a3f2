"""Straight hairs never through the skin (issue 13 item 2, SPEC §9): which drawn hairs cross a face,
decided exactly on their points, and the coat's hairs turned up to clear it."""

import numpy as np

from test_groom_longfur import _coat, _hairs, _valley
from usd_hairfield.groom import crossing
from usd_hairfield.groom.crossing import RisingFaces, crossing_hairs
from usd_hairfield.mesh.topology import build_trimesh


def _floor_and_wall():
    """Triangle 0 on the floor z = 0 (corners (0,0), (1,0), (0,1)); triangle 1 a wall in the plane
    x = 2 facing −x, spanning y 0…1 and z 0…1, sharing no corner with it."""
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [2, 0, 1], [2, 1, 0]], dtype=float)
    return build_trimesh(points, np.array([3, 3]), np.array([0, 1, 2, 3, 4, 5]))


def _grid(*lines):
    """(3, n, k) float32 coordinates of polylines given as (n, 3) lists."""
    return np.ascontiguousarray(np.array(lines, dtype=np.float32).transpose(2, 1, 0))


def test_a_polyline_crosses_a_face_only_through_it():
    mesh = _floor_and_wall()
    faces = RisingFaces.of(mesh, 3.0)
    # the wall rises over the floor's plane within reach: it is listed for the floor
    assert list(faces.face[faces.first[0]:faces.first[1]]) == [1]
    root = [0.25, 0.25, 0.0]
    lines = _grid(
        [root, [1.0, 0.25, 0.2], [2.5, 0.25, 0.3]],        # through the wall at (2, 0.25, 0.27)
        [root, [1.0, 0.25, 0.5], [2.5, 0.25, 1.5]],        # over its top edge (z = 1 − y at x = 2)
        [root, [1.0, 1.5, 0.2], [2.5, 2.0, 0.3]],          # beside it (y > 1 at x = 2)
        [root, [1.0, 0.25, 0.2], [2.0, 0.25, 0.3]],        # ends on the wall: touching counts
        [root, [1.0, 0.25, 0.2], [1.9, 0.25, -0.1]],       # dips below its root's plane
    )
    crosses, dips = crossing_hairs(faces, lines, np.zeros(5, dtype=np.int64))
    assert crosses.tolist() == [True, False, False, True, False]
    assert dips.tolist() == [False, False, False, False, True]


def test_faces_out_of_reach_or_below_the_plane_are_not_listed():
    mesh = _floor_and_wall()
    # their bounding spheres (radius 0.745 about the centroids, 1.700 apart) lie 0.21 apart
    assert len(RisingFaces.of(mesh, 0.2).face) == 0
    assert len(RisingFaces.of(mesh, 0.22).face) == 2            # each in front of the other
    # a face whose corners lie on or below the floor's plane is not listed however near (nor the
    # floor for it: the floor lies behind its plane x = 1.5, facing +x)
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1.5, 0, 0], [1.5, 0, -1], [1.5, 1, 0]], dtype=float)
    sunk = build_trimesh(points, np.array([3, 3]), np.array([0, 1, 2, 3, 4, 5]))
    assert len(RisingFaces.of(sunk, 3.0).face) == 0


def test_the_dense_and_the_blocked_tables_are_the_same(monkeypatch):
    mesh = _valley(60.0)
    dense = RisingFaces.of(mesh, 2.5)
    from usd_hairfield.groom import reach

    monkeypatch.setattr(crossing, "DENSE_PAIRS", 0)
    monkeypatch.setattr(reach, "DENSE_PAIRS", 64)          # blocks of space, a cube's triangles each
    searched = RisingFaces.of(mesh, 2.5)
    np.testing.assert_array_equal(dense.first, searched.first)
    np.testing.assert_array_equal(dense.face, searched.face)
    assert len(dense.face) > 0


def test_short_hair_two_edges_from_a_steep_fold_is_turned_up_over_the_wall(monkeypatch):
    # Hair 2.5 edges long (a short coat, drawn straight) heading at a fold that rises at 60°: the
    # hairs rooted one to two edges before it, whose triangles touch nothing of the wall, would pass
    # under the wall's faces; they are turned up in their own plane just enough to clear them.
    rise = np.radians(60.0)
    along = lambda p: np.broadcast_to([1.0, 0.0, 0.0], p.shape)  # noqa: E731
    coat = _coat(_valley(60.0), along, 2.5, count=3000)
    from usd_hairfield.groom import streamlines
    monkeypatch.setattr(streamlines.Skin, "keep_drawn_outside", lambda self, *args: None)
    drawn = _coat(_valley(60.0), along, 2.5, count=3000)
    hairs, before = _hairs(coat), _hairs(drawn)
    under = lambda h: h[1:][(h[1:, 0] > 0.0) & (h[1:, 2] < np.tan(rise) * h[1:, 0] - 1e-6)]  # noqa: E731
    inner = [(h, b) for h, b in zip(hairs, before) if 1.0 < h[0, 1] < 7.0]
    assert sum(len(under(b)) for _, b in inner) > 50                     # drawn straight: under the wall
    assert sum(len(under(h)) for h, _ in inner) == 0                     # turned up: none
    moved = [(h, b) for h, b in inner if not np.array_equal(h, b)]
    # only hairs that reach the fold move, none rooted farther than their length from it
    assert moved and all(-2.5 <= b[0, 0] <= 0.0 for _, b in moved)
    # turned, not bent: the same root, the same length, a steeper rise
    for h, b in moved:
        np.testing.assert_array_equal(h[0], b[0])
        assert abs(np.linalg.norm(np.diff(h, axis=0), axis=1).sum() - 2.5) < 1e-4
        assert h[-1, 2] > b[-1, 2]


def test_a_convex_skin_lists_nothing_and_is_left_out_at_once(monkeypatch):
    # A closed convex piece alone lies on or below each of its faces' planes: its triangles are left
    # out of the table at once; searched pair by pair, they list nothing either. Two spheres within
    # reach of each other are not alone, and each one's faces rise over the other's planes.
    from meshes import icosphere
    from usd_hairfield.mesh.topology import build_trimesh

    sphere = icosphere(3, radius=1.0)
    assert len(RisingFaces.of(sphere, 1.0).face) == 0
    monkeypatch.setattr(crossing, "convex_triangles", lambda mesh, reach: np.zeros(len(mesh.triangles), bool))
    assert len(RisingFaces.of(sphere, 1.0).face) == 0
    monkeypatch.undo()
    pair = build_trimesh(np.concatenate([sphere.points, sphere.points + [2.2, 0.0, 0.0]]),
                         np.full(2 * len(sphere.triangles), 3),
                         np.concatenate([sphere.triangles, sphere.triangles + len(sphere.points)]).ravel())
    listed = RisingFaces.of(pair, 0.5)
    owner = np.repeat(np.arange(len(pair.triangles)), np.diff(listed.first))
    half = len(sphere.triangles)
    assert len(listed.face) > 0 and np.all((owner < half) != (listed.face < half))


def test_a_face_of_no_area_is_never_crossed():
    # A sliver whose corners lie on a line, above the floor: it has no inside; a hair passing
    # beside its end (0.07 past it, its box overlapping the sliver's) crosses nothing.
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0.5], [2, 0.5, 0.5], [2, 1, 0.5]], dtype=float)
    mesh = build_trimesh(points, np.array([3, 3]), np.array([0, 1, 2, 3, 4, 5]))
    faces = RisingFaces.of(mesh, 3.0)
    lines = _grid([[0.25, 0.25, 0.0], [1.0, 0.6, 0.3], [2.5, 1.3, 0.6]])     # at x = 2: y 1.07, z 0.5
    crosses, dips = crossing_hairs(faces, lines, np.zeros(1, dtype=np.int64))
    assert not crosses[0] and not dips[0]
