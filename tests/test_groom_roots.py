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
    assert len(tri) == 6320 and cv < 0.25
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
