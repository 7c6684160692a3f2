"""Root sampling: blue noise (follicle-like) against white noise, seamless blocks, exact counts."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshes import grid_plane, torus
from usd_hairfield.groom import CoatRequest, roots
from usd_hairfield.groom.density import density_field
from usd_hairfield.groom.sampling import allocate, spread


def positions(mesh, tri, bary):
    return np.einsum("ij,ijk->ik", bary, mesh.points[mesh.triangles[tri]])


def nearest_cv(points, keep=None):
    d = cKDTree(points).query(points, k=2)[0][:, 1]
    d = d if keep is None else d[keep]
    return d.std() / d.mean(), d


def plane_density(size=10.0):
    mesh = grid_plane(20, 20, size)
    return mesh, density_field(mesh, CoatRequest(mm_per_unit=1.0))


def interior(p, size=10.0, margin=1.0):
    return np.all((p[:, :2] > margin) & (p[:, :2] < size - margin), axis=1)


def test_blue_noise_is_even_and_white_noise_is_not():
    mesh, density = plane_density()
    tri, bary = roots.blue_noise_roots(density, 6320, np.random.default_rng(0))
    p = positions(mesh, tri, bary)
    cv, d = nearest_cv(p, interior(p))
    assert len(tri) == 6320 and cv < 0.25    # 0.22–0.23 (1.25 stratified candidates a root; 1.5 random: 0.24)
    assert d.min() > 0.4 / np.sqrt(63.2)                 # no two follicles almost on top of each other
    tri, bary = roots.white_noise_roots(density, 6320, np.random.default_rng(0))
    p = positions(mesh, tri, bary)
    assert 0.47 < nearest_cv(p, interior(p))[0] < 0.57   # Poisson process: 0.52


def test_blocks_join_without_seams(monkeypatch):
    mesh, density = plane_density()
    whole = positions(mesh, *roots.blue_noise_roots(density, 6320, np.random.default_rng(0)))
    monkeypatch.setattr(roots, "BLOCK_HAIRS", 700)
    assert len(roots._blocks(mesh, density.area_mm2, 6320)) >= 9
    tri, bary = roots.blue_noise_roots(density, 6320, np.random.default_rng(0))
    assert len(tri) == 6320
    blocked = positions(mesh, tri, bary)
    cv_whole, d_whole = nearest_cv(whole, interior(whole))
    cv_blocked, d_blocked = nearest_cv(blocked, interior(blocked))
    assert cv_blocked < cv_whole + 0.03
    assert d_blocked.min() > 0.8 * d_whole.min()


def test_curved_surface_and_exact_counts():
    mesh = torus(24, 12, 10.0, 3.5)
    density = density_field(mesh, CoatRequest(mm_per_unit=1.0))
    for n in (1, 17, 3000):
        tri, bary = roots.blue_noise_roots(density, n, np.random.default_rng(n))
        assert len(tri) == n
        np.testing.assert_allclose(bary.sum(axis=1), 1.0)
        assert bary.min() >= 0.0
    assert nearest_cv(positions(mesh, tri, bary))[0] < 0.3


def test_allocation_helpers():
    np.testing.assert_array_equal(allocate(10, [1, 1, 1]), [4, 3, 3])
    assert allocate(0, [1, 2]).tolist() == [0, 0]
    counts = spread(450, np.ones(6400), np.random.default_rng(0))
    assert counts.sum() == 450 and set(counts) <= {0, 1}
    assert counts[:3200].sum() == pytest.approx(225, abs=1)   # not heaped on the first triangles


def test_greedy_disks_is_sequential_dart_throwing():
    # Known answer: throw the darts one by one in priority order, keeping each that is at least the
    # mean of the two radii away from every dart kept so far.
    rng = np.random.default_rng(3)
    pos = np.c_[rng.random((400, 2)) * 10.0, np.zeros(400)]
    radius = rng.uniform(0.4, 1.0, 400)
    priority = rng.permutation(400)
    expected = np.zeros(400, dtype=bool)
    for i in np.argsort(priority):
        d = np.linalg.norm(pos[expected] - pos[i], axis=1)
        expected[i] = np.all(d >= 0.5 * (radius[expected] + radius[i]))
    np.testing.assert_array_equal(roots.greedy_disks(pos, radius, priority), expected)


def test_threaded_pair_search_finds_every_pair_once(monkeypatch):
    rng = np.random.default_rng(4)
    pos = rng.random((3000, 3)) * [20.0, 5.0, 1.0]
    expected = cKDTree(pos).query_pairs(0.3, output_type="ndarray")
    monkeypatch.setattr(roots, "_SPLIT_POINTS", 100)
    for threads in (1, 2, 3):
        a, b = roots._pairs(pos, 0.3, threads)
        found = np.sort(np.c_[a, b], axis=1)
        assert len(found) == len(expected)
        np.testing.assert_array_equal(np.unique(found, axis=0), np.unique(expected, axis=0))


def test_seam_sees_every_placed_root_within_the_margin():
    rng = np.random.default_rng(5)
    placed = [rng.random((2000, 3)) * [10.0, 10.0, 0.1] for _ in range(2)]
    radius = [np.full(2000, 0.2), np.full(2000, 0.3)]
    block = rng.random((500, 3)) * [3.0, 3.0, 0.1] + [6.0, 2.0, 0.0]
    far = roots.Placed.of(rng.random((100, 3)) + [20.0, 0.0, 0.0], np.full(100, 0.2))   # bounds miss
    near_pos, near_radius = roots._near([roots.Placed.of(p, r) for p, r in zip(placed, radius)] + [far],
                                        block, 0.5)
    everything = np.concatenate(placed)
    within = cKDTree(block).query(everything, distance_upper_bound=0.5)[0] < 0.5
    chosen = {tuple(p) for p in near_pos}
    assert within.sum() > 50 and all(tuple(p) in chosen for p in everything[within])
    assert len(near_pos) < 0.5 * len(everything)          # a shell around the block, not the box
    assert len(near_radius) == len(near_pos)


def test_roots_are_deterministic_and_independent_of_threads(monkeypatch):
    mesh, density = plane_density()
    monkeypatch.setattr(roots, "_SPLIT_POINTS", 1000)
    runs = []
    for threads in (2, 1, 2):
        monkeypatch.setattr(roots, "SEARCH_THREADS", threads)
        tri, bary = roots.blue_noise_roots(density, 6320, np.random.default_rng(7))
        runs.append(tri.tobytes() + bary.tobytes())
    assert runs[0] == runs[1] == runs[2]
