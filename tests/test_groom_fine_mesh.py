"""Long fur on a finely tessellated mesh (issue 13): the reach table's memory follows the skin's
samples, not the triangles times the samples within a hair's reach."""

import tracemalloc

import numpy as np

from meshes import icosphere
from usd_hairfield.groom.reach import ReachTable


def test_reach_table_of_a_fine_mesh_stays_small_and_free_over_a_sphere():
    # 20,480 triangles, hairs 1.2 radii long (over 35 edges): the table triangle by triangle paired
    # every triangle with ~200 skin samples and traced 1.2 GiB; one stand-in a cube, 70 MiB.
    mesh = icosphere(5, radius=1.0)
    tracemalloc.start()
    try:
        table = ReachTable.of(mesh, 1.2, np.radians(20.0))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 256 * 2**20
    # A sphere neither rises above a hair nor falls away by 40° within 1.2 radii (a chord of 1.29
    # radii does): the stand-ins, judging the fall less their cube's turn of the normal (7°) and
    # from up to their margin away, stop hairs shorter than that (conservative), but none shorter
    # than 0.9 radii.
    assert table.free.shape == (len(mesh.triangles), 16)
    assert table.least.min() > 0.9
    # Every triangle's frame is a unit tangent frame near its own normal.
    centre = mesh.points[mesh.triangles].mean(axis=1)
    normal = centre / np.linalg.norm(centre, axis=1)[:, None]
    assert np.allclose(np.linalg.norm(table.first, axis=1), 1.0)
    assert np.abs(np.einsum("ij,ij->i", table.first, normal)).max() < 0.1


def test_the_last_pass_never_judges_a_point_beyond_its_grid_s_reach():
    # A grid four edges wide lists every face within four edges of a point, and some beyond: the
    # nearest of those need not be the nearest face, and a point seven edges over a sphere was
    # judged behind one of them (134 of 20,000) and pulled down to it. Beyond the cells' width
    # nothing is reported: the point is at least that far from the skin.
    from meshes import icosphere as sphere
    from usd_hairfield.groom.clearance import face_grid, keep_outside
    from usd_hairfield.mesh.geometry import median_edge_length

    mesh = sphere(6, radius=1.0)
    edge = median_edge_length(mesh)
    grid = face_grid(mesh, 4.0 * edge)
    d = np.random.default_rng(0).normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    found, closest, _ = grid.nearest(d * (1.0 + 7.0 * edge))
    assert not found.any()
    found, closest, _ = grid.nearest(d * (1.0 + 2.0 * edge))
    assert found.all()
    np.testing.assert_allclose(np.linalg.norm(d * (1.0 + 2.0 * edge) - closest, axis=1), 2.0 * edge, rtol=0.01)
    # hairs standing straight out of the sphere, seven edges long in segments of one, keep every point
    lines = d[:500, None] * (1.0 + edge * np.arange(8.0))[None, :, None]
    np.testing.assert_array_equal(keep_outside(grid, lines, np.full(500, 0.05 * edge)), lines)


def test_a_segment_longer_than_the_grid_s_cells_is_still_kept_out_of_the_skin():
    # A long straight hair's segments can be longer than the pass's cells (sized for streamlines):
    # such a segment may end deeper in the skin than a cell, with no face within its cells; its end
    # is judged by the nearest face its cell lists, and lifted out.
    from meshes import icosphere as sphere
    from usd_hairfield.groom.clearance import FaceGrid, keep_outside

    mesh = sphere(3, radius=1.0)
    grid = FaceGrid.of(mesh, 0.1)
    direction = np.array([0.3, 0.5, 0.81])
    direction /= np.linalg.norm(direction)
    lines = np.array([[direction * 1.2, direction * 1.05, direction * 0.83]])
    kept = keep_outside(grid, lines, np.array([0.01]))
    assert np.linalg.norm(kept[0, 2]) > 0.98                          # out of the sphere again
    np.testing.assert_allclose(np.linalg.norm(np.diff(kept[0], axis=0), axis=1), [0.15, 0.22], rtol=1e-6)
