"""Direction maps (SPEC §6): tangent frames, rasterisation, dilation, files read back through OIIO."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from meshes import grid_plane, single_triangle, torus
from usd_hairfield.errors import MapError
from usd_hairfield.io.density_map import read_density_map, read_image, sample_bilinear
from usd_hairfield.io.map_formats import direction_map_name
from usd_hairfield.io.maps import bake_direction_map, direction_map_pixels
from usd_hairfield.io.tangent_frames import tangent_frames

TORUS_MAJOR, TORUS_MINOR = 1.0, 0.35


# --- analytic fields standing in for the field stage (same duck type) ------------------------------

class PlaneField:
    """On the z = 0 plane: the direction turns with x, ``(cos x, sin x, 0)``; normal +z."""

    def directions(self, mesh, triangle, barycentric):
        x = _positions(mesh, triangle, barycentric)[:, 0]
        return np.stack([np.cos(x), np.sin(x), np.zeros_like(x)], axis=1)

    def normals(self, mesh, triangle, barycentric):
        return np.tile([0.0, 0.0, 1.0], (len(triangle), 1))


class TorusField:
    """On the torus: the analytic normal, and a direction that spirals at an angle varying with z."""

    def normals(self, mesh, triangle, barycentric):
        p = _positions(mesh, triangle, barycentric)
        ring = p * [1.0, 1.0, 0.0]
        ring *= TORUS_MAJOR / np.linalg.norm(ring, axis=1, keepdims=True)
        normal = p - ring
        return normal / np.linalg.norm(normal, axis=1, keepdims=True)

    def directions(self, mesh, triangle, barycentric):
        p = _positions(mesh, triangle, barycentric)
        normal = self.normals(mesh, triangle, barycentric)
        around = np.stack([-p[:, 1], p[:, 0], np.zeros(len(p))], axis=1)
        around /= np.linalg.norm(around, axis=1, keepdims=True)
        angle = 0.6 + 1.5 * p[:, 2] / TORUS_MINOR
        return np.cos(angle)[:, None] * around + np.sin(angle)[:, None] * np.cross(normal, around)


def _positions(mesh, triangle, barycentric):
    return np.einsum("hk,hkj->hj", barycentric, mesh.points[mesh.triangles[triangle]])


def _torus_with_atlas(n_major=32, n_minor=16):
    """A torus whose outer half is one UV island and whose inner half is a second, mirrored one.

    The islands are cut along the u seam and along both z-extreme rings, and packed into a layout
    nothing else in the package uses.
    """
    mesh = torus(n_major, n_minor, TORUS_MAJOR, TORUS_MINOR)
    i, j = np.divmod(mesh.triangles, n_minor)
    u, v = i / n_major, j / n_minor
    # Unwrap the seams: a triangle spanning the wrap-around gets its low corners moved up by one turn.
    u = np.where(u.max(axis=1, keepdims=True) - u > 0.5, u + 1.0, u)
    v = np.where(v.max(axis=1, keepdims=True) - v > 0.5, v + 1.0, v)
    outer = (v.mean(axis=1) < 0.25) | (v.mean(axis=1) > 0.75)
    v_outer = (v + 0.25) % 1.0 * 2.0                      # 0..1 across the outer half
    st_outer = np.stack([0.03 + 0.9 * u, 0.55 + 0.4 * v_outer], axis=-1)
    st_inner = np.stack([0.95 - 0.9 * u, 0.05 + 0.4 * (2.0 * v - 0.5)], axis=-1)   # mirrored in u
    st = np.where(outer[:, None, None], st_outer, st_inner)
    return mesh, st, outer


def _random_roots(mesh, count, seed=7):
    rng = np.random.default_rng(seed)
    triangle = rng.integers(0, len(mesh.triangles), count)
    bary = rng.dirichlet(np.ones(3), count)
    return triangle, bary


def _reference_frames(mesh, st, triangle, normals):
    """T from ∂P/∂u of each root's triangle (a direct 2×2 solve), projected on the normal; B = N × T."""
    p = mesh.points[mesh.triangles[triangle]]
    uv = st[triangle]
    duv = np.stack([uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]], axis=1)          # (h, 2 edges, 2)
    dp = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=1)              # (h, 2 edges, 3)
    jacobian = np.linalg.solve(duv, dp)                                         # rows ∂P/∂u, ∂P/∂v
    t = jacobian[:, 0] - np.einsum("hj,hj->h", jacobian[:, 0], normals)[:, None] * normals
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t, np.cross(normals, t)


def _read_spec(path):
    buf = oiio.ImageBuf(str(path))
    assert not buf.has_error, buf.geterror()
    return buf.spec()


def _angles_deg(a, b):
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.einsum("hj,hj->h", a, b), -1.0, 1.0)))


# --- tier 1: by hand ----------------------------------------------------------------------------

def test_tangent_frame_of_one_triangle_by_hand():
    mesh = single_triangle([(0, 0, 0), (2, 0, 0), (0, 1, 1)])
    st = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    normal = np.array([[0.0, -1.0, 1.0]]) / np.sqrt(2.0)
    t, b = tangent_frames(mesh, st, [0], [[1 / 3, 1 / 3, 1 / 3]], normal)
    # ∂P/∂u = (2, 0, 0) already lies in the plane normal to N.
    np.testing.assert_allclose(t, [[1.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(b, [[0.0, 1.0, 1.0]] / np.sqrt(2.0), atol=1e-12)

    mirrored = st[:, :, ::-1]                       # u and v swapped: a mirrored UV triangle
    t, b = tangent_frames(mesh, mirrored, [0], [[1 / 3, 1 / 3, 1 / 3]], normal)
    np.testing.assert_allclose(t, [[0.0, 1.0, 1.0]] / np.sqrt(2.0), atol=1e-12)   # ∂P/∂u = (0, 1, 1)
    np.testing.assert_allclose(b, [[-1.0, 0.0, 0.0]], atol=1e-12)                 # N × T


def test_tangent_frame_projects_onto_the_smooth_normal_and_falls_back_on_degenerate_uvs():
    mesh = single_triangle()
    tilted = np.array([[np.sin(0.3), 0.0, np.cos(0.3)]])
    st = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    t, b = tangent_frames(mesh, st, [0], [[1.0, 0.0, 0.0]], tilted)
    np.testing.assert_allclose(t, [[np.cos(0.3), 0.0, -np.sin(0.3)]], atol=1e-12)
    np.testing.assert_allclose(b, [[0.0, 1.0, 0.0]], atol=1e-12)

    collapsed = np.zeros((1, 3, 2))
    t, b = tangent_frames(mesh, collapsed, [0], [[1.0, 0.0, 0.0]])
    assert np.isfinite(t).all() and np.isfinite(b).all()
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("hj,hj->h", t, [[0.0, 0.0, 1.0]]), 0.0, atol=1e-12)


def test_direction_map_name():
    assert direction_map_name("/A/B/Body", "exr") == "A_B_Body_direction.exr"
    assert direction_map_name("/A/B/Body", "png") == "A_B_Body_direction.png"
    assert direction_map_name("/Set{look=red}/Body") == "Set_look_red__Body_direction.exr"
    with pytest.raises(MapError, match="unsupported"):
        direction_map_name("/A", "jpg")


# --- tier 2: the raster -------------------------------------------------------------------------

def test_plane_texels_hold_the_field_on_the_uv_frame_with_st_origin_bottom_left():
    mesh = grid_plane(4, 4, size=2.0)
    st = 0.1 + 0.4 * mesh.points[mesh.triangles][..., :2]   # u = 0.1 + 0.4 x, v = 0.1 + 0.4 y
    res = 50
    pixels = direction_map_pixels(mesh, st, PlaneField(), res)
    assert pixels.shape == (res, res, 4) and pixels.dtype == np.float32
    centre = (np.arange(res) + 0.5) / res
    u, v = np.meshgrid(centre, centre[::-1])                 # image row 0 holds the top (v near 1)
    inside = (u > 0.1) & (u < 0.9) & (v > 0.1) & (v < 0.9)
    np.testing.assert_array_equal(pixels[..., 3][inside], 1.0)
    x = (u - 0.1) / 0.4
    np.testing.assert_allclose(pixels[..., 0][inside], np.cos(x[inside]), atol=1e-5)
    np.testing.assert_allclose(pixels[..., 1][inside], np.sin(x[inside]), atol=1e-5)
    # Texels no triangle touches are uncovered; every texel is finite and the B channel is 0.
    far = (u < 0.08) | (u > 0.92) | (v < 0.08) | (v > 0.92)
    np.testing.assert_array_equal(pixels[..., 3][far], 0.0)
    assert np.isfinite(pixels).all()
    np.testing.assert_array_equal(pixels[..., 2], 0.0)


def test_mirrored_island_reads_back_through_its_own_frame():
    mesh = grid_plane(4, 4, size=1.0)
    st = mesh.points[mesh.triangles][..., :2] * [-0.8, 0.8] + [0.9, 0.1]   # u decreases with x
    pixels = direction_map_pixels(mesh, st, PlaneField(), 40)
    row, col = 20, 20                                         # u = v = 0.5125
    x = (0.9 - (col + 0.5) / 40) / 0.8
    # T = ∂P/∂u = -x̂, B = ẑ × T = -ŷ: (cos x, sin x) reads as (-cos x, -sin x).
    np.testing.assert_allclose(pixels[row, col, :2], [-np.cos(x), -np.sin(x)], atol=1e-5)


class ByTriangle:
    """Direction x̂ on triangle 0 and ŷ on every other triangle of a z = 0 plane."""

    def directions(self, mesh, triangle, barycentric):
        angle = np.where(triangle == 0, 0.0, np.pi / 2)
        return np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=1)

    def normals(self, mesh, triangle, barycentric):
        return np.tile([0.0, 0.0, 1.0], (len(triangle), 1))


def test_overlapping_islands_first_triangle_wins():
    mesh = grid_plane(1, 1)                                   # triangles (0,0)(1,0)(1,1) and (0,0)(1,1)(0,1)
    st = np.tile(np.array([[[0.1, 0.1], [0.9, 0.1], [0.9, 0.9]]]), (2, 1, 1))   # both on one UV triangle
    pixels = direction_map_pixels(mesh, st, ByTriangle(), 32)
    covered = pixels[..., 3] == 1
    assert covered.sum() > 300
    # On triangle 1 the same UVs make ∂P/∂u = x̂ as well, so its ŷ would read (0, 1).
    np.testing.assert_allclose(pixels[covered][:, :2], np.tile([1.0, 0.0], (covered.sum(), 1)), atol=1e-6)


def test_texels_inside_a_triangle_beat_texels_a_lower_triangle_only_touches():
    mesh = grid_plane(1, 1)
    st = 0.1 + 0.8 * mesh.points[mesh.triangles][..., :2]
    res = 31
    pixels = direction_map_pixels(mesh, st, ByTriangle(), res)
    centre = (np.arange(res) + 0.5) / res
    u, v = np.meshgrid(centre, centre[::-1])
    inside = (u > 0.1) & (u < 0.9) & (v > 0.1) & (v < 0.9)
    np.testing.assert_allclose(pixels[inside & (v < u)][:, :2], [[1.0, 0.0]] * int((inside & (v < u)).sum()),
                               atol=1e-6)
    np.testing.assert_allclose(pixels[inside & (v > u)][:, :2], [[0.0, 1.0]] * int((inside & (v > u)).sum()),
                               atol=1e-6)


def test_pixels_just_outside_islands_are_filled_with_unit_directions():
    mesh, st, _ = _torus_with_atlas(16, 8)
    pixels = direction_map_pixels(mesh, st, TorusField(), 64)
    covered = pixels[..., 3] == 1
    grown = covered.copy()
    for axis in (0, 1):
        for shift in (-1, 1):
            grown |= np.roll(covered, shift, axis=axis)
    ring = grown & ~covered
    assert ring.sum() > 100
    np.testing.assert_allclose(np.hypot(pixels[..., 0], pixels[..., 1])[ring], 1.0, atol=1e-3)
    np.testing.assert_array_equal(pixels[..., 3][~covered], 0.0)
    # Far outside too: nothing is left zero for a mip level to average in.
    assert np.hypot(pixels[..., 0], pixels[..., 1]).min() > 0.5


# --- tier 3: known answers through real files -----------------------------------------------------

@pytest.fixture(scope="module")
def torus_maps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("maps")
    mesh, st, outer = _torus_with_atlas()
    exr = bake_direction_map(mesh, st, TorusField(), folder / "torus", resolution=256)
    png = bake_direction_map(mesh, st, TorusField(), folder / "torus.png", resolution=256, make_tx=True)
    return mesh, st, outer, exr, png


def test_map_agrees_with_root_directions_on_unseen_uvs(torus_maps):
    mesh, st, outer, exr, _ = torus_maps
    assert exr.suffix == ".exr" and exr.exists()
    image = read_image(exr)
    triangle, bary = _random_roots(mesh, 4000)
    field = TorusField()
    normals = field.normals(mesh, triangle, bary)
    t, b = _reference_frames(mesh, st, triangle, normals)
    direction = field.directions(mesh, triangle, bary)
    expected = np.stack([np.einsum("hj,hj->h", direction, t), np.einsum("hj,hj->h", direction, b)], axis=1)
    root_st = np.einsum("hk,hkj->hj", bary, st[triangle])

    sampled = sample_bilinear(image, root_st)
    error = _angles_deg(sampled[:, :2], expected)
    assert np.median(error) < 4.0
    assert np.median(error[~outer[triangle]]) < 4.0          # the mirrored island too
    assert (sampled[:, 3] > 0).all()                          # alpha covers every root

    res = image.shape[0]
    col = np.clip((root_st[:, 0] * res).astype(int), 0, res - 1)
    row = np.clip(((1.0 - root_st[:, 1]) * res).astype(int), 0, res - 1)
    nearest = image[row, col]
    assert (nearest[:, 3] == 1).all()
    assert np.median(_angles_deg(nearest[:, :2], expected)) < 4.0


def test_map_of_the_solved_field_agrees_with_its_root_directions(tmp_path):
    from usd_hairfield.field import FieldConstraints, solve_field

    mesh, st, _ = _torus_with_atlas(24, 12)
    constraints = FieldConstraints.none(mesh.n_points, len(mesh.triangles), mesh.n_edges)
    constraints.vertex[[0, mesh.n_points // 2 + 6]] = [-1.0, 1.0]          # a source and a sink
    field = solve_field(mesh, constraints)
    png = bake_direction_map(mesh, st, field, tmp_path / "solved.png", resolution=256)
    triangle, bary = _random_roots(mesh, 2000, seed=3)
    t, b = _reference_frames(mesh, st, triangle, field.normals(mesh, triangle, bary))
    direction = field.directions(mesh, triangle, bary)
    expected = np.stack([np.einsum("hj,hj->h", direction, t), np.einsum("hj,hj->h", direction, b)], axis=1)
    sampled = sample_bilinear(read_image(png), np.einsum("hk,hkj->hj", bary, st[triangle]))
    assert np.median(_angles_deg(2.0 * sampled[:, :2] - 1.0, expected)) < 4.0
    assert (sampled[:, 3] > 0).all()


def test_files_have_the_asked_resolution_and_formats(torus_maps):
    *_, exr, png = torus_maps
    for path, fmt in ((exr, oiio.HALF), (png, oiio.UINT8)):
        spec = _read_spec(path)
        assert (spec.width, spec.height, spec.nchannels) == (256, 256, 4)
        assert spec.format == fmt
        assert spec.channelnames == ("R", "G", "B", "A")


def test_png_is_the_exr_through_the_flow_map_encoding(torus_maps):
    *_, exr, png = torus_maps
    linear = read_image(exr)
    encoded = read_image(png) * 255.0
    expected = np.concatenate([(0.5 + 0.5 * linear[..., :3]) * 255.0, linear[..., 3:] * 255.0], axis=-1)
    # Half floats then 8-bit rounding: at most one level apart.
    assert np.abs(encoded - expected).max() <= 0.5 + 1e-3 * 255
    np.testing.assert_array_equal(np.unique(encoded[..., 3]), [0.0, 255.0])


def test_mip_mapped_tx_beside_the_map(torus_maps):
    *_, png = torus_maps
    tx = png.with_suffix(".tx")
    spec = _read_spec(tx)
    buf = oiio.ImageBuf(str(tx))
    assert buf.nmiplevels == 9                                   # 256 … 1
    assert (spec.tile_width, spec.tile_height) == (64, 64)      # make_texture's default tiles
    for level in range(buf.nmiplevels):                          # each level halves the one above
        assert oiio.ImageBuf(str(tx), 0, level).spec().width == 256 >> level
    np.testing.assert_allclose(read_image(tx), read_image(png), atol=1e-6)


def test_painted_density_map_is_sampled_bilinearly_with_st_origin_bottom_left(tmp_path):
    res = 16
    centre = (np.arange(res) + 0.5) / res
    u, v = np.meshgrid(centre, centre[::-1])
    painted = (0.25 * u + 0.5 * v).astype(np.float32)[..., None]   # linear: bilinear sampling is exact
    buf = oiio.ImageBuf(oiio.ImageSpec(res, res, 1, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), painted)
    assert buf.write(str(tmp_path / "density.exr")), buf.geterror()

    mesh = grid_plane(2, 2)
    st = 0.1 + 0.8 * mesh.points[mesh.triangles][..., :2]
    triangle, bary = _random_roots(mesh, 200)
    root_st = np.einsum("hk,hkj->hj", bary, st[triangle])
    values = read_density_map(tmp_path / "density.exr", st, triangle, bary)
    np.testing.assert_allclose(values, 0.25 * root_st[:, 0] + 0.5 * root_st[:, 1], atol=1e-6)

    with pytest.raises(MapError, match="missing.exr"):
        read_density_map(tmp_path / "missing.exr", st, triangle, bary)


# --- errors ---------------------------------------------------------------------------------------

def _plane_and_st():
    mesh = grid_plane(2, 2)
    return mesh, mesh.points[mesh.triangles][..., :2]


def test_unwritable_folder_raises_map_error_and_leaves_no_file(tmp_path):
    mesh, st = _plane_and_st()
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the textures folder should be")
    with pytest.raises(MapError, match="not_a_folder"):
        bake_direction_map(mesh, st, PlaneField(), blocker / "textures" / "map.exr", resolution=8)

    taken = tmp_path / "taken.exr"
    taken.mkdir()                                   # the final rename cannot replace a folder
    with pytest.raises(MapError, match="taken.exr"):
        bake_direction_map(mesh, st, PlaneField(), taken, resolution=8)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["not_a_folder", "taken.exr"]
    assert list(taken.iterdir()) == []


@pytest.mark.parametrize("kwargs, message", [
    ({"resolution": 0}, "resolution"),
    ({"resolution": 8, "file_format": "png"}, "does not match"),
])
def test_bad_arguments_raise_map_error(tmp_path, kwargs, message):
    mesh, st = _plane_and_st()
    with pytest.raises(MapError, match=message):
        bake_direction_map(mesh, st, PlaneField(), tmp_path / "map.exr", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_bad_st_and_uvs_outside_the_square_raise_map_error():
    mesh, st = _plane_and_st()
    with pytest.raises(MapError, match="shape"):
        direction_map_pixels(mesh, st[:, :2], PlaneField(), 8)
    with pytest.raises(MapError, match="nothing to bake"):
        direction_map_pixels(mesh, st + 5.0, PlaneField(), 8)
