"""Long hair lies over the skin (issue 13, SPEC §9): streamlines that follow the field and the body,
rise no steeper than the lift, keep their length, never pass through the skin, and hang under gravity."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from meshes import grid_plane, icosphere, torus
from usd_hairfield.groom import CoatRequest, grow_coat
from usd_hairfield.mesh.geometry import normalize_rows, vertex_normals

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "paper"
#: One straight type, every hair ``length`` mm long (scene unit = 1 mm).
STRAIGHT = {"awl": {"fraction": 0.0}, "auchene": {"fraction": 0.0}, "zigzag": {"fraction": 0.0}}


class Stand:
    """A stand-in field: ``along(points)`` (h, 3) projected onto the skin's smooth normal."""

    def __init__(self, mesh, along):
        self.along = along
        self.vertex_normals = vertex_normals(mesh)

    def normals(self, mesh, tri, bary):
        return normalize_rows(np.einsum("ij,ijk->ik", bary, self.vertex_normals[mesh.triangles[tri]]))

    def directions(self, mesh, tri, bary, normals=None):
        n = self.normals(mesh, tri, bary) if normals is None else normals
        a = self.along(np.einsum("ij,ijk->ik", bary, mesh.points[mesh.triangles[tri]]))
        return normalize_rows(a - np.einsum("ij,ij->i", a, n)[:, None] * n)


def _coat(mesh, along, length, **request):
    types = {"guard": {"fraction": 1.0, "lengthMean": length, "lengthStdDev": 0.0}, **STRAIGHT}
    return grow_coat(mesh, Stand(mesh, along), CoatRequest(mm_per_unit=1.0, hair_types=types, seed=5,
                                                             **request))


def _hairs(coat):
    return np.split(coat.points.astype(np.float64), np.cumsum(coat.curve_vertex_counts)[:-1])


def _meridian(p):
    return np.broadcast_to([0.0, 0.0, -1.0], p.shape)                # source north, sink south


def _zonal(p):
    return np.stack([-p[:, 1], p[:, 0], np.zeros(len(p))], axis=1)   # along the circles of latitude


def test_sphere_hair_follows_its_meridian_no_steeper_than_the_lift_and_keeps_its_length():
    coat = _coat(icosphere(4, 1.0), _meridian, 1.5, count=400)
    lift = np.radians(20.0)
    checked = 0
    for hair in _hairs(coat):
        if not 0.0 < hair[0, 2] < 0.6:          # 1.5 rad south from there stays off the sink
            continue
        seg = np.diff(hair, axis=0)
        foot = normalize_rows(hair[:-1])         # the sphere's closest point and normal
        elevation = np.arcsin(np.clip(np.einsum("ij,ij->i", normalize_rows(seg), foot), -1, 1))
        assert elevation.max() <= lift + np.radians(1.5)
        assert elevation[0] == pytest.approx(lift, abs=np.radians(1.0))
        # along the meridian: over the tangent plane at its foot, every segment heads south
        flat = normalize_rows(seg - np.einsum("ij,ij->i", seg, foot)[:, None] * foot)
        south = normalize_rows(_meridian(foot) + foot[:, 2:] * foot)
        assert np.einsum("ij,ij->i", flat, south).min() > np.cos(np.radians(5.0))
        assert np.all(np.diff(hair[:, 2]) < 0)               # southwards all the way
        assert np.linalg.norm(seg, axis=1).sum() == pytest.approx(1.5, rel=0.03)
        assert len(hair) >= 11                               # segments a tenth of the hair
        checked += 1
    assert checked > 100


def test_torus_hair_along_the_big_circle_never_enters_the_tube():
    major, minor = 1.0, 0.35
    mesh = torus(48, 24, major, minor)
    coat = _coat(mesh, _zonal, 2 * minor, count=3000)
    first = np.cumsum(coat.curve_vertex_counts) - coat.curve_vertex_counts
    free = np.setdiff1d(np.arange(len(coat.points)), first)   # roots lie on the skin itself
    assert np.all(_winding(coat.points[free].astype(np.float64), mesh) < 0.5)
    # and the hair runs along the tube: its tips stay within a tube radius of its surface
    p = coat.points.astype(np.float64)
    core = np.hypot(np.hypot(p[:, 0], p[:, 1]) - major, p[:, 2])
    assert core.max() < 2 * minor
    lengths = [np.linalg.norm(np.diff(h, axis=0), axis=1).sum() for h in _hairs(coat)]
    np.testing.assert_allclose(lengths, 2 * minor, rtol=0.03)


def test_gravity_hangs_zonal_hair_and_never_through_the_skin():
    mesh = icosphere(4, 1.0)
    straight = _coat(mesh, _zonal, 1.5, count=600)
    hung = _coat(mesh, _zonal, 1.5, count=600, gravity=1.0, down=(0.0, 0.0, -1.0))
    tips = lambda c: c.points[np.cumsum(c.curve_vertex_counts) - 1].astype(np.float64)  # noqa: E731
    flanks = np.abs(tips(straight)[:, 2]) < 0.5
    assert np.mean(tips(hung)[flanks, 2] - tips(straight)[flanks, 2]) < -0.3
    # nothing inside the polygonal sphere (its faces lie at least 0.99 from the centre at level 4)
    assert np.linalg.norm(hung.points, axis=1).min() > 0.99
    lengths = [np.linalg.norm(np.diff(h, axis=0), axis=1).sum() for h in _hairs(hung)]
    np.testing.assert_allclose(lengths, 1.5, rtol=0.03)


def test_open_grid_hair_pulled_into_it_stays_above_it():
    mesh = grid_plane(8, 8, 10.0)                           # z = 0, front side up
    coat = _coat(mesh, lambda p: np.broadcast_to([1.0, 0.3, 0.0], p.shape), 6.0, count=300,
                 gravity=1.0, down=(0.0, 0.0, -1.0))
    assert coat.points[:, 2].min() >= 0.0
    lengths = [np.linalg.norm(np.diff(h, axis=0), axis=1).sum() for h in _hairs(coat)]
    np.testing.assert_allclose(lengths, 6.0, rtol=0.03)


def _winding(points, mesh):
    """Generalised winding numbers of points against a closed mesh (van Oosterom–Strackee)."""
    out = []
    for chunk in np.array_split(points, max(1, len(points) // 2000)):
        a, b, c = (mesh.points[mesh.triangles[:, k]][None] - chunk[:, None] for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("pti,pti->pt", a, np.cross(b, c))
        dot = lambda x, y: np.einsum("pti,pti->pt", x, y)  # noqa: E731
        den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb
        out.append(np.arctan2(det, den).sum(axis=1) / (2 * np.pi))
    return np.concatenate(out)


def _mouse_hair(tmp_path, length_scale, count=20000):
    from pxr import Usd

    import usd_hairfield
    from usd_hairfield import authoring
    from usd_hairfield.mesh.read import read_mesh_input

    source = tmp_path / f"mouse{len(list(tmp_path.iterdir()))}" / "mouse.usda"
    source.parent.mkdir()
    shutil.copy(EXAMPLES / source.name.replace("mouse", "kappa3_mouse"), source)
    stage = Usd.Stage.Open(str(source))
    body = stage.GetPrimAtPath("/Mouse/Body")
    authoring.apply_hair_field(body, length_scale=length_scale, count=count)
    stage.Save()
    result = usd_hairfield.process(source)
    hair = Usd.Stage.Open(str(result.hair_layer))
    curves = hair.GetPrimAtPath("/Mouse/Body_hair/curves")
    points = np.asarray(curves.GetAttribute("points").Get(), dtype=np.float64)
    counts = np.asarray(curves.GetAttribute("curveVertexCounts").Get())
    widths = np.asarray(curves.GetAttribute("widths").Get(), dtype=np.float64)
    return read_mesh_input(body).mesh, points, counts, widths


def test_long_haired_mouse_lies_outside_its_body(tmp_path, monkeypatch):
    from usd_hairfield.groom import streamlines
    from usd_hairfield.mesh.closest import nearest_on_mesh

    mesh, points, counts, widths = _mouse_hair(tmp_path, 5.0)
    roots = np.cumsum(counts) - counts
    free = np.setdiff1d(np.arange(len(points)), roots)       # roots lie on the skin itself
    sample = np.random.default_rng(0).choice(free, 6000, replace=False)
    inside = sample[_winding(points[sample], mesh) > 0.5]
    # Straight hairs put 11 % of these points inside, the streamlines before the last pass 1.1 %
    # (the ears' hairs passed through the head): none now, but for points within their radius of
    # a face (a winding number that close to the skin is the faces' rounding).
    _, closest = nearest_on_mesh(mesh, points[inside])
    assert np.all(np.linalg.norm(points[inside] - closest, axis=1) <= 0.5 * widths[inside] + 1e-6)
    # each hair as long as drawn: the pass turns segments, keeping their length (hair by hair
    # against the same coat without it)
    monkeypatch.setattr(streamlines, "keep_outside", lambda grid, lines, clearance: lines)
    monkeypatch.setattr(streamlines, "keep_runs_outside", lambda *args: None)
    _, drawn, drawn_counts, _ = _mouse_hair(tmp_path, 5.0)
    np.testing.assert_array_equal(drawn_counts, counts)
    assert (_winding(drawn[sample], mesh) > 0.5).mean() > 0.005          # the pass had work to do
    np.testing.assert_allclose(_lengths(points, roots), _lengths(drawn, roots), rtol=0.03)


def test_mouse_of_middling_fur_has_no_streamline_point_inside_its_body(tmp_path):
    # At lengthScale 2.5 a third of the hairs are streamlines shorter than the last pass's checked
    # length (their straight line would meet a fold): their walk keeps them over the skin below
    # them, and 0.06 % of their points lay inside the body at a fold beside it before every
    # streamline went through the pass.
    from usd_hairfield.groom.streamlines import checked_length

    mesh, points, counts, _ = _mouse_hair(tmp_path, 2.5, count=8000)
    roots = np.cumsum(counts) - counts
    laid = counts >= 11                                   # streamlines have at least 10 segments
    short = np.flatnonzero(laid & (_lengths(points, roots) <= checked_length(mesh)))
    assert len(short) > 1000
    at = np.concatenate([np.arange(roots[h] + 1, roots[h] + counts[h]) for h in short])
    assert (_winding(points[at], mesh) > 0.5).sum() == 0


def test_short_coated_mouse_has_no_point_inside_its_body(tmp_path, monkeypatch):
    # Drawn straight in their roots' frames, 48 of these 6,000 points (0.8 %) lay inside the
    # faceted body, most of them the first point, under the root's own face. Turned up to clear it
    # and the valley ahead, 9 did (0.15 %), at folds farther off (ears, legs beside the belly);
    # the hairs that still cross a face are now turned up until they clear it: none.
    from usd_hairfield.groom import streamlines

    mesh, points, counts, _ = _mouse_hair(tmp_path, 1.0)
    roots = np.cumsum(counts) - counts
    free = np.setdiff1d(np.arange(len(points)), roots)
    sample = np.random.default_rng(0).choice(free, 6000, replace=False)
    assert (_winding(points[sample], mesh) > 0.5).sum() == 0
    # against the same coat drawn without the crossing test: some were inside, every hair keeps
    # its length, and few hairs move
    monkeypatch.setattr(streamlines.Skin, "keep_drawn_outside", lambda self, *args: None)
    _, drawn, drawn_counts, _ = _mouse_hair(tmp_path, 1.0)
    np.testing.assert_array_equal(drawn_counts, counts)
    assert (_winding(drawn[sample], mesh) > 0.5).sum() > 0
    np.testing.assert_allclose(_lengths(points, roots), _lengths(drawn, roots), rtol=1e-5)
    moved = np.unique(np.searchsorted(roots, np.flatnonzero((points != drawn).any(axis=1)), side="right"))
    assert 0 < len(moved) < 0.02 * len(counts)


def _lengths(points, roots):
    segment = np.r_[np.linalg.norm(np.diff(points, axis=0), axis=1), 0.0]
    segment[roots[1:] - 1] = 0.0                               # no segment between two hairs
    return np.add.reduceat(segment, roots)


def _valley(rise_degrees):
    """An open 8 × 8 sheet of unit quads, flat for x < 0 and rising at ``rise_degrees`` past the
    fold at x = 0 (a valley along y)."""
    from usd_hairfield.mesh.topology import build_trimesh

    xs, ys = np.meshgrid(np.arange(-4.0, 5.0), np.arange(0.0, 9.0), indexing="xy")
    points = np.stack([xs.ravel(), ys.ravel(), np.tan(np.radians(rise_degrees)) * np.maximum(xs.ravel(), 0.0)], 1)
    i, j = np.meshgrid(np.arange(8), np.arange(8), indexing="xy")
    v0 = (j * 9 + i).ravel()
    quads = np.stack([v0, v0 + 1, v0 + 10, v0 + 9], axis=1)
    return build_trimesh(points, np.full(len(quads), 4), quads.ravel())


def test_short_hair_leaving_its_triangle_across_a_valley_clears_the_face_beyond():
    # Hair 1.5 edges long (a short coat: drawn straight in its root's frame) crossing a fold that
    # rises at 50°, steeper than the 20° lift plus the smooth normal's lean there: drawn as before,
    # 155 of the 360 points past the fold of the hairs below lay under the rising face.
    rise = np.radians(50.0)
    coat = _coat(_valley(50.0), lambda p: np.broadcast_to([1.0, 0.0, 0.0], p.shape), 1.5, count=3000)
    hairs = _hairs(coat)
    # roots on the triangles with an edge on the fold (each unit quad's lower right half beside it)
    fx, fy = np.array([h[0, 0] + 1.0 for h in hairs]), np.array([h[0, 1] % 1.0 for h in hairs])
    y = np.array([h[0, 1] for h in hairs])
    beside = [h for h, ok in zip(hairs, (0 < fx) & (fx < 1) & (fx >= fy) & (1 < y) & (y < 7)) if ok]
    assert len(beside) > 60
    past = np.concatenate([h[1:][h[1:, 0] > 0.0] for h in beside])
    assert len(past) > 150
    assert np.all(past[:, 2] >= np.tan(rise) * past[:, 0] - 1e-6)
    # turned up, not bent: every hair keeps its drawn length
    lengths = [np.linalg.norm(np.diff(h, axis=0), axis=1).sum() for h in beside]
    np.testing.assert_allclose(lengths, 1.5, rtol=1e-5)

