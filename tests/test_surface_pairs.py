"""Root conflicts found on the skin's triangles: the same darts as the search in space, in less time.

Known answer: dart throwing with conflicts searched in space (every pair closer than the mean of the
radii) on the same candidates and seed. The surface search must keep exactly the same darts on a
curved skin with a density that varies by a factor of four, and at sharp folds (an accordion whose
faces turn by more than a right angle), where points far from any edge meet across the fold.
"""

import numpy as np
from scipy.spatial import cKDTree

from meshes import folded_sheet, grid_plane, torus
from usd_hairfield.groom import CoatRequest, roots
from usd_hairfield.groom.density import density_field
from usd_hairfield.groom.surface_pairs import TrianglePlanes, largest_radius, pairs_within_triangles
from usd_hairfield.mesh.topology import build_trimesh


def accordion(folds=6, depth=0.8):
    """A 4 × 1 sheet pleated along x: faces sloping ±2 (normals 127° apart across every fold)."""
    sheet = grid_plane(2 * folds, 2, 4.0)
    points = sheet.points * [1.0, 0.25, 1.0]
    step = 4.0 / (2 * folds)
    points[:, 2] = np.where(np.round(points[:, 0] / step).astype(int) % 2 == 1, depth * step * 2.5, 0.0)
    return build_trimesh(points, np.full(len(sheet.triangles), 3), sheet.triangles.ravel())


def candidates(mesh, n, seed, varying=False):
    density = density_field(mesh, CoatRequest(mm_per_unit=1.0))
    rng = np.random.default_rng(seed)
    tri, bary, pos, rho = roots.draw_candidates(density, int(1.5 * n), rng)
    if varying:                                   # radii over a factor of two (density ×4) along x
        rho = rho * (1.0 + 3.0 * (pos[:, 0] - pos[:, 0].min()) / np.ptp(pos[:, 0]))
    rho *= n / density.expected_hairs
    return tri, bary, pos, roots.RADIUS_FACTOR / np.sqrt(rho)


def both_ways(mesh, n, seed, varying=False):
    tri, bary, pos, radius = candidates(mesh, n, seed, varying)
    skin = roots.on_skin(mesh, TrianglePlanes.of(mesh), tri, bary, radius)
    fixed = np.zeros((0, 3)), np.zeros(0)
    in_space = roots.dart_throw(pos, radius, *fixed, n, np.random.default_rng(seed))
    on_skin = roots.dart_throw(pos, radius, *fixed, n, np.random.default_rng(seed), skin)
    return in_space, on_skin, skin.band


def test_same_darts_as_the_search_in_space_on_a_curved_skin():
    in_space, on_skin, band = both_ways(torus(24, 12, 10.0, 3.5), 6000, 1, varying=True)
    np.testing.assert_array_equal(on_skin, in_space)
    assert band.mean() < 0.6                      # most pairs were found on the triangles' planes


def test_same_darts_across_folds_sharper_than_a_right_angle():
    mesh = accordion()
    in_space, on_skin, band = both_ways(mesh, 4000, 2)
    np.testing.assert_array_equal(on_skin, in_space)


def test_the_pairs_on_a_triangle_are_those_closer_than_their_mean_radius():
    mesh = torus(12, 6, 10.0, 3.5)
    tri, bary, pos, radius = candidates(mesh, 3000, 3, varying=True)
    planes = TrianglePlanes.of(mesh)
    i, j = pairs_within_triangles(planes, tri, bary, radius, largest_radius(planes, tri, radius))
    found = {(min(a, b), max(a, b)) for a, b in zip(i.tolist(), j.tolist())}
    assert len(found) == len(i)                   # each pair once
    pairs = cKDTree(pos).query_pairs(radius.max(), output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    close = (np.linalg.norm(pos[a] - pos[b], axis=1) < 0.5 * (radius[a] + radius[b])) & (tri[a] == tri[b])
    expected = {(min(p, q), max(p, q)) for p, q in zip(a[close].tolist(), b[close].tolist())}
    assert len(expected) > 100 and found == expected


def test_two_sheets_pressed_together_each_keep_their_density():
    # The sheet folded flat onto itself, 1/100 of the spacing apart: each half is its own skin.
    mesh = folded_sheet(n=8, gap=1e-4)
    density = density_field(mesh, CoatRequest(mm_per_unit=1.0))
    tri, bary = roots.blue_noise_roots(density, 4000, np.random.default_rng(4))
    pos = np.einsum("ij,ijk->ik", bary, mesh.points[mesh.triangles[tri]])
    front = mesh.points[mesh.triangles[tri], 2].max(axis=1) == 0.0      # the half left in place
    assert abs(front.mean() - 0.5) < 0.02
    for half in (pos[front], pos[~front]):
        d = cKDTree(half).query(half, k=2)[0][:, 1]
        assert d.std() / d.mean() < 0.3           # blue noise on each sheet (white noise: 0.52)
