"""The coat on a mouse-like body: counts, regions, type shares, shapes, widths, lift, determinism."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshes import grid_plane, uv_sphere
from usd_hairfield.groom.shapes import LAID_SEGMENTS
from usd_hairfield.groom import (MOUSE_REGION_DENSITY, CoatRequest, Region, grow_chunk, grow_coat,
                                 plan_coat, summarize_coat)
from usd_hairfield.groom.coat import Coat, most_points
from usd_hairfield.mesh.geometry import normalize_rows, triangle_areas, vertex_normals
from usd_hairfield.mesh.topology import build_trimesh


class AxisField:
    """A stand-in tangent field: a fixed axis projected onto the skin, smooth vertex normals."""

    def __init__(self, mesh, axis=(-1.0, 0.0, 0.0)):
        self.axis = np.asarray(axis, dtype=np.float64)
        self.vertex_normals = vertex_normals(mesh)

    def normals(self, mesh, tri, bary):
        return normalize_rows(np.einsum("ij,ijk->ik", bary, self.vertex_normals[mesh.triangles[tri]]))

    def directions(self, mesh, tri, bary, normals=None):
        n = self.normals(mesh, tri, bary) if normals is None else normals
        return normalize_rows(self.axis - (n @ self.axis)[:, None] * n)


def mouse_body():
    """A 20 × 8 × 7 mm ellipsoid (scene unit = 1 mm) with five regions at the paper's densities."""
    sphere = uv_sphere(48, 24)
    points = sphere.points * [10.0, 4.0, 3.5]
    mesh = build_trimesh(points, sphere.face_vertex_counts, sphere.face_vertex_indices)
    counts = mesh.face_vertex_counts
    centre = np.add.reduceat(points[mesh.face_vertex_indices], mesh.face_offsets) / counts[:, None]
    x, z = centre[:, 0], centre[:, 2]
    labels = np.select([x > 5, x > 1, z >= 0, x < -4], ["neck", "shoulder", "back", "legs"], "belly")
    regions = tuple(Region(name, np.flatnonzero(labels == name), MOUSE_REGION_DENSITY[name])
                    for name in MOUSE_REGION_DENSITY)
    return mesh, regions


@pytest.fixture(scope="module")
def mouse():
    mesh, regions = mouse_body()
    field = AxisField(mesh)
    request = CoatRequest(mm_per_unit=1.0, regions=regions, seed=7)
    plan = plan_coat(mesh, field, request)
    coat = grow_chunk(mesh, field, plan, 0, plan.n_hairs)
    return mesh, field, request, plan, coat


def split(coat):
    """Per-hair (k_i, 3) float64 point arrays."""
    return np.split(coat.points.astype(np.float64), np.cumsum(coat.curve_vertex_counts)[:-1])


def turns(hair):
    """Turning angles in degrees at the interior points of a polyline."""
    seg = normalize_rows(np.diff(hair, axis=0))
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", seg[:-1], seg[1:]), -1, 1)))


def test_counts_match_density_times_area_overall_and_per_region(mouse):
    mesh, _, request, plan, coat = mouse
    area = triangle_areas(mesh)
    face_area = np.bincount(mesh.tri_face, area, minlength=mesh.n_faces)
    expected = {r.name: r.density * face_area[r.faces].sum() for r in request.regions}
    assert abs(coat.n_hairs - sum(expected.values())) <= 0.03 * sum(expected.values())
    summary = summarize_coat(coat, plan)
    for name, want in expected.items():
        assert summary.per_region[name] == pytest.approx(want, rel=0.05), name
        assert summary.density[name] == pytest.approx(MOUSE_REGION_DENSITY[name], rel=0.05), name


def test_type_shares_are_the_papers_within_half_a_point(mouse):
    *_, coat = mouse
    assert coat.type_names[:4] == ("guard", "awl", "auchene", "zigzag")
    share = np.bincount(coat.type_id, minlength=len(coat.type_names)) / coat.n_hairs
    np.testing.assert_allclose(share[:4], [0.023, 0.244, 0.019, 0.715], atol=0.005)
    assert share[4:].sum() == 0          # no snout region: no whiskers


def test_bend_counts_per_type(mouse):
    *_, coat = mouse
    hairs = split(coat)
    sharp = np.array([(turns(h) >= 45).sum() for h in hairs])
    soft = np.array([((turns(h) > 15) & (turns(h) < 45)).sum() for h in hairs])
    # Nothing in between: every turn is clearly a bend or not — except where a hair lies over the
    # ends of the body (curvature radius b²/a ≈ 1.2 mm, shorter than any hair) and follows the skin
    # round them as a streamline (SPEC §9): a few per cent of the hairs.
    ends = np.array([np.abs(h[:, 0]).max() > 9.5 for h in hairs])
    assert soft[~ends].sum() == 0 and (soft > 0).mean() < 0.06
    name = np.array(coat.type_names)[coat.type_id]
    assert np.mean(np.isin(sharp[name == "zigzag"], (3, 4))) >= 0.9
    assert set(sharp[name == "zigzag"]) == {3, 4}                 # both counts occur
    assert np.mean(sharp[name == "auchene"] == 1) >= 0.9
    assert np.mean(sharp[name == "guard"] == 0) >= 0.9
    assert np.mean(sharp[name == "awl"] == 0) >= 0.9


def test_zigzag_bends_alternate_in_the_normal_direction_plane(mouse):
    mesh, field, _, plan, coat = mouse
    hairs = split(coat)
    n = field.normals(mesh, coat.root_triangle, coat.root_barycentric)
    d = coat.root_direction.astype(np.float64)
    side = np.cross(d, n)
    for i in np.flatnonzero(coat.type_id == coat.type_names.index("zigzag"))[:200]:
        seg = np.diff(hairs[i], axis=0)
        assert np.abs(seg @ side[i]).max() < 1e-4 * np.linalg.norm(seg, axis=1).max() + 1e-6
        # signed turns about the side axis alternate
        s = normalize_rows(seg)
        signed = np.cross(s[:-1], s[1:]) @ side[i]
        big = signed[np.abs(signed) > np.sin(np.radians(45))]
        assert np.all(np.sign(big[1:]) != np.sign(big[:-1]))


def test_sizes_rank_and_widths_are_diameters(mouse):
    *_, plan, coat = mouse
    s = summarize_coat(coat, plan)
    assert max(s.mean_length_mm, key=s.mean_length_mm.get) == "guard"
    root_width = coat.widths[np.cumsum(coat.curve_vertex_counts) - coat.curve_vertex_counts]
    mean_d = {t: root_width[coat.type_id == i].mean() for i, t in enumerate(coat.type_names)
              if (coat.type_id == i).any()}
    assert min(mean_d, key=mean_d.get) == "zigzag"
    microns = coat.widths * 1000.0                     # scene unit = 1 mm
    assert microns.min() >= 5.0 and microns.max() <= 150.0
    assert 5.0 <= root_width.min() * 1000 and root_width.max() * 1000 <= 150.0
    owner = np.repeat(np.arange(coat.n_hairs), coat.curve_vertex_counts)
    same = owner[1:] == owner[:-1]
    assert np.all(coat.widths[1:][same] <= coat.widths[:-1][same])     # tapers root → tip
    assert coat.points.shape[0] / coat.n_hairs >= 4


def test_roots_on_skin_lift_angle_and_no_diving(mouse):
    mesh, field, request, _, coat = mouse
    first = np.cumsum(coat.curve_vertex_counts) - coat.curve_vertex_counts
    roots = np.einsum("ij,ijk->ik", coat.root_barycentric, mesh.points[mesh.triangles[coat.root_triangle]])
    np.testing.assert_allclose(coat.points[first], roots, atol=1e-5)
    n = field.normals(mesh, coat.root_triangle, coat.root_barycentric)
    seg = coat.points[first + 1].astype(np.float64) - roots
    lift = np.degrees(np.arcsin(np.einsum("ij,ij->i", normalize_rows(seg), n)))
    assert abs(np.median(lift) - request.lift_angle) < 5.0
    # Heights above the root's tangent plane never go back down towards the skin near the root, for
    # the hairs drawn in their root's frame; the streamlines (SPEC §9: those round the ends of the
    # body, about a tenth) follow the skin instead, and no point of any hair dives into the body
    # (the polygonal skin lies within 2 % inside the ellipsoid).
    owner = np.repeat(np.arange(coat.n_hairs), coat.curve_vertex_counts)
    height = np.einsum("ij,ij->i", coat.points - roots[owner], n[owner])
    laid = coat.curve_vertex_counts > LAID_SEGMENTS
    assert height[~laid[owner]].min() > -1e-5 and 0 < laid.mean() < 0.2
    inside = ((coat.points.astype(np.float64) / np.array([10.0, 4.0, 3.5])) ** 2).sum(axis=1)
    assert inside.min() > 0.97
    # The hair lies towards its field direction.
    tips = first + coat.curve_vertex_counts - 1
    ahead = np.einsum("ij,ij->i", coat.points[tips] - roots, coat.root_direction)
    assert np.all(ahead > 0)


def test_roots_are_blue_noise(mouse):
    mesh, *_, coat = mouse
    roots = np.einsum("ij,ijk->ik", coat.root_barycentric, mesh.points[mesh.triangles[coat.root_triangle]])
    nearest = cKDTree(roots).query(roots, k=2)[0][:, 1]
    assert nearest.std() / nearest.mean() < 0.35


def test_rerun_is_identical_and_chunking_does_not_matter(mouse):
    mesh, field, request, plan, coat = mouse
    again = grow_coat(mesh, field, request)
    assert again.points.tobytes() == coat.points.tobytes()
    assert again.widths.tobytes() == coat.widths.tobytes()
    assert again.root_barycentric.tobytes() == coat.root_barycentric.tobytes()
    cuts = [0, 1, 777, 5000, plan.n_hairs]
    parts = [grow_chunk(mesh, field, plan, a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    assert np.concatenate([p.points for p in parts]).tobytes() == coat.points.tobytes()
    assert np.concatenate([p.widths for p in parts]).tobytes() == coat.widths.tobytes()
    assert np.concatenate([p.root_direction for p in parts]).tobytes() == coat.root_direction.tobytes()
    other = plan_coat(mesh, field, CoatRequest(mm_per_unit=1.0, regions=request.regions, seed=8))
    assert not np.array_equal(other.root_barycentric[:100], plan.root_barycentric[:100])


def test_blocks_of_any_size_fill_the_same_chunk_within_its_bound_of_points(mouse):
    mesh, field, request, plan, coat = mouse
    small = grow_chunk(mesh, field, plan, 0, plan.n_hairs, block=1000)
    for name in ("points", "widths", "curve_vertex_counts", "type_id", "root_triangle",
                 "root_barycentric", "root_direction", "region_id"):
        assert getattr(small, name).tobytes() == getattr(coat, name).tobytes(), name
    most = np.array([most_points(t) for t in plan.types])
    assert np.all(coat.curve_vertex_counts <= most[coat.type_id])
    # Streamlines are the longest hairs: under gravity every hair is one.
    fallen = plan_coat(mesh, field, CoatRequest(mm_per_unit=1.0, regions=request.regions, count=500,
                                                gravity=1.0))
    laid = grow_chunk(mesh, field, fallen, 0, fallen.n_hairs)
    assert np.all(laid.curve_vertex_counts <= most[laid.type_id])
    assert np.any(laid.curve_vertex_counts == most[laid.type_id])   # the bound is reached
    with pytest.raises(ValueError, match="hairs"):
        Coat.filled([coat], coat.n_hairs + 1, len(coat.points))


def test_explicit_count_spreads_in_proportion_to_density(mouse):
    mesh, field, request, *_ = mouse
    plan = plan_coat(mesh, field, CoatRequest(mm_per_unit=1.0, regions=request.regions, count=5000))
    assert plan.n_hairs == 5000
    per = np.bincount(plan.region_id, minlength=5)
    area = plan.region_area_mm2[:5]
    dens = np.array([r.density for r in request.regions])
    np.testing.assert_allclose(per, 5000 * dens * area / (dens @ area), rtol=0.08)


def test_wind_control_one_straight_type_white_noise():
    mesh = grid_plane(10, 10, 10.0)
    request = CoatRequest(mm_per_unit=1.0, method="wind", wind_direction=(1.0, 1.0, -3.0), density=None,
                          preset="mouse", count=4000, seed=3)
    coat = grow_coat(mesh, None, request)
    assert coat.type_names == ("straight",) and np.all(coat.type_id == 0)
    assert max(turns(h).max() for h in split(coat)[:500]) < 15
    np.testing.assert_allclose(coat.root_direction, np.tile([0.5 ** 0.5, 0.5 ** 0.5, 0], (4000, 1)),
                               atol=1e-6)
    roots = np.einsum("ij,ijk->ik", coat.root_barycentric, mesh.points[mesh.triangles[coat.root_triangle]])
    inner = np.all((roots[:, :2] > 1) & (roots[:, :2] < 9), axis=1)
    nearest = cKDTree(roots).query(roots, k=2)[0][:, 1][inner]
    assert 0.45 < nearest.std() / nearest.mean() < 0.6      # white noise: ≈ 0.52


def test_tips_taper_to_the_types_tip_taper(mouse):
    *_, coat = mouse
    first = np.cumsum(coat.curve_vertex_counts) - coat.curve_vertex_counts
    tip = first + coat.curve_vertex_counts - 1
    root = coat.widths[first].astype(np.float64)
    for name, want in (("guard", 0.15), ("zigzag", 0.3)):
        mine = coat.type_id == coat.type_names.index(name)
        # tips are the type's tipTaper times the root, but not thinner than 5 µm (scene unit = 1 mm)
        expected = np.maximum(want * root[mine], 0.005)
        np.testing.assert_allclose(coat.widths[tip][mine], expected, rtol=1e-5, err_msg=name)


@pytest.mark.parametrize("lift", [5.0, 45.0, 90.0])
def test_any_lift_angle_is_exact_and_never_dives(lift):
    mesh = grid_plane(4, 4, 2.0)
    field = AxisField(mesh, axis=(1.0, 0.0, 0.0))
    coat = grow_coat(mesh, field, CoatRequest(mm_per_unit=1.0, lift_angle=lift, count=300, seed=4))
    first = np.cumsum(coat.curve_vertex_counts) - coat.curve_vertex_counts
    seg = normalize_rows(coat.points[first + 1].astype(np.float64) - coat.points[first])
    np.testing.assert_allclose(np.degrees(np.arcsin(np.clip(seg[:, 2], -1, 1))), lift, atol=0.05)
    assert coat.points[:, 2].min() >= 0.0
    assert np.isfinite(coat.points).all() and np.isfinite(coat.widths).all()
