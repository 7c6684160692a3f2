"""Follicle patterning (rootPattern = "follicles"): waves evenly spread by type, exact shares,
regional densities, follicle size setting hair size, determinism."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshes import grid_plane
from test_groom_coat import AxisField
from usd_hairfield.errors import InputError
from usd_hairfield.groom import CoatRequest, follicles, grow_chunk, plan_coat
from usd_hairfield.groom.presets import MOUSE
from usd_hairfield.groom.request import Region, check_request
from usd_hairfield.groom.sampling import allocate

SIZE = 20.0                                     # mm, scene unit = 1 mm
FREE = [t for t in MOUSE if not t.regions]      # the four pelage types (no whisker region here)


@pytest.fixture(scope="module")
def plane():
    return grid_plane(20, 20, SIZE)


def plans(plane, **kw):
    request = dict(mm_per_unit=1.0, seed=3, **kw)
    return (plan_coat(plane, AxisField(plane), CoatRequest(root_pattern="follicles", **request)),
            plan_coat(plane, AxisField(plane), CoatRequest(**request)))


def roots(mesh, plan):
    return np.einsum("ij,ijk->ik", plan.root_barycentric, mesh.points[mesh.triangles[plan.root_triangle]])


def nn_cv(points, margin=2.0):
    """Coefficient of variation of the nearest-neighbour distance, away from the plane's border."""
    d = cKDTree(points).query(points, k=2)[0][:, 1]
    inside = np.all((points[:, :2] > margin) & (points[:, :2] < SIZE - margin), axis=1)
    return d[inside].std() / d[inside].mean()


def test_every_type_is_evenly_spread_by_itself(plane):
    follicle, blue = plans(plane)
    p, q = roots(plane, follicle), roots(plane, blue)
    cv = {t.name: nn_cv(p[follicle.type_id == i]) for i, t in enumerate(follicle.types) if not t.regions}
    random = {t.name: nn_cv(q[blue.type_id == i]) for i, t in enumerate(blue.types) if not t.regions}
    # White noise gives 0.52; blue noise with the type drawn at random is white noise within a rare type.
    assert cv["guard"] < 0.2 and random["guard"] > 0.4
    assert cv["auchene"] < 0.25
    for name in cv:
        assert cv[name] < random[name] - 0.05, (name, cv[name], random[name])
    # The whole set is at least as even as blue noise, and no two follicles nearly coincide.
    assert nn_cv(p) < nn_cv(q) + 0.02
    assert cKDTree(p).query(p, k=2)[0][:, 1].min() > 0.3 / np.sqrt(63.2)


def test_later_waves_keep_their_distance_from_earlier_ones(plane):
    follicle, _ = plans(plane)
    p = roots(plane, follicle)
    guard = follicle.type_id == [t.name for t in follicle.types].index("guard")
    gap = cKDTree(p[guard]).query(p[~guard])[0]
    assert np.quantile(gap, 0.01) > 0.4 / np.sqrt(63.2)


def test_shares_are_exact_and_the_same_as_blue_noise(plane):
    follicle, blue = plans(plane)
    assert follicle.n_hairs == blue.n_hairs == round(SIZE * SIZE * 63.2)
    counts = np.bincount(follicle.type_id, minlength=len(follicle.types))
    assert np.array_equal(counts, np.bincount(blue.type_id, minlength=len(blue.types)))
    shares = [0.0 if t.regions else t.fraction for t in follicle.types]
    assert np.array_equal(counts, allocate(follicle.n_hairs, shares))


def test_densities_on_two_regions(plane):
    left = np.flatnonzero(np.arange(plane.n_faces) % 20 < 10)         # x < 10 mm
    right = np.setdiff1d(np.arange(plane.n_faces), left)
    follicle, _ = plans(plane, regions=(Region("back", left, 40.0), Region("neck", right, 80.0)))
    area = SIZE * SIZE / 2
    per_region = np.bincount(follicle.region_id, minlength=2)
    assert per_region[0] / area == pytest.approx(40.0, rel=0.02)
    assert per_region[1] / area == pytest.approx(80.0, rel=0.02)
    guard = [t.name for t in follicle.types].index("guard")
    for region in (0, 1):
        mine = follicle.region_id == region
        assert np.mean(follicle.type_id[mine] == guard) == pytest.approx(0.023, rel=0.15)


def hair_sizes(mesh, plan):
    """The coat, and every hair's polyline length and root diameter (mm)."""
    coat = grow_chunk(mesh, AxisField(mesh), plan, 0, plan.n_hairs)
    hair = np.repeat(np.arange(coat.n_hairs), coat.curve_vertex_counts)
    step = np.linalg.norm(np.diff(coat.points.astype(np.float64), axis=0), axis=1)
    inside = hair[1:] == hair[:-1]
    length = np.bincount(hair[1:][inside], weights=step[inside], minlength=coat.n_hairs)
    start = np.concatenate([[0], np.cumsum(coat.curve_vertex_counts)[:-1]])
    return coat, length, coat.widths[start].astype(np.float64)


def test_follicle_size_sets_length_and_diameter(plane):
    follicle, blue = plans(plane)
    for plan, correlated in ((follicle, True), (blue, False)):
        coat, length, diameter = hair_sizes(plane, plan)
        for i, t in enumerate(plan.types):
            mine = coat.type_id == i
            if mine.sum() < 100:
                continue
            r = np.corrcoef(length[mine], diameter[mine])[0, 1]
            if correlated:
                assert r > 0.95, (t.name, r)
                # the type's distributions are kept
                assert diameter[mine].mean() * 1e3 == pytest.approx(t.diameter_mean, rel=0.03)
                assert length[mine].mean() == pytest.approx(t.length_mean, rel=0.03)
                # the larger half of the follicles grows the longer and the thicker hairs
                big = diameter[mine] > np.median(diameter[mine])
                assert length[mine][big].min() >= length[mine][~big].max() - 1e-3 * t.length_mean
            else:
                assert abs(r) < 0.15, (t.name, r)


def test_same_seed_same_bytes_other_seed_other_roots(plane):
    request = CoatRequest(mm_per_unit=1.0, seed=3, root_pattern="follicles", count=4000)
    a, b = (plan_coat(plane, AxisField(plane), request) for _ in range(2))
    for name in ("root_triangle", "root_barycentric", "type_id"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
    c = plan_coat(plane, AxisField(plane), CoatRequest(mm_per_unit=1.0, seed=4, root_pattern="follicles",
                                                       count=4000))
    assert a.root_barycentric.tobytes() != c.root_barycentric.tobytes()


def test_unknown_root_pattern_is_refused():
    with pytest.raises(InputError, match="rootPattern"):
        check_request(CoatRequest(root_pattern="hexagons"))


def test_waves_go_largest_follicle_first_rare_before_common():
    order = [MOUSE[i].name for i in follicles.wave_order(MOUSE)]
    assert order == ["vibrissa", "guard", "auchene", "awl", "zigzag"]


def test_the_spacing_law_comes_from_the_reaction_diffusion_patch():
    smallest, mean, cv = follicles.patch_spacing(follicles.simulate_patch())
    assert smallest == pytest.approx(follicles.RD_NN_MIN, abs=0.02)
    assert mean == pytest.approx(follicles.RD_NN_MEAN, abs=0.02)
    assert cv < 0.1                                   # spots, evenly spaced: no clumps, no gaps
    assert follicles.INHIBITION < follicles.RD_NN_MIN


def test_validation_reports_an_unknown_root_pattern():
    from pathlib import Path

    from pxr import Sdf, Usd

    from usd_hairfield.schema import tokens
    from usd_hairfield.validation.checks import field_settings

    stage = Usd.Stage.Open(str(Path(__file__).parents[1] / "examples" / "paper" / "kappa0_plane.usda"))
    prim = next(p for p in stage.Traverse() if p.GetTypeName() == "Mesh")
    assert field_settings(prim) == []
    prim.CreateAttribute(tokens.ROOT_PATTERN, Sdf.ValueTypeNames.Token).Set("hexagons")
    assert any("rootPattern" in message for _, message in field_settings(prim))
