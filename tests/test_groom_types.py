"""Hair types: presets, exact shares, HairTypeAPI overrides and additions, region-limited whiskers."""

import numpy as np
import pytest

from meshes import grid_plane
from usd_hairfield.errors import ConstraintError
from usd_hairfield.groom import CoatRequest, Region, grow_coat, plan_coat, resolve_types
from usd_hairfield.groom.coat import allocate_types
from test_groom_coat import AxisField
from test_groom_density import FlatField


def test_allocation_is_exact_and_seeded():
    types = resolve_types("mouse")
    region_id = np.full(1000, -1, dtype=np.int32)
    a = allocate_types(types, region_id, (), np.random.default_rng(1))
    # The paper's shares add up to 100.1 %: they are normalised, then rounded by largest remainder.
    np.testing.assert_array_equal(np.bincount(a, minlength=5), [23, 244, 19, 714, 0])
    b = allocate_types(types, region_id, (), np.random.default_rng(2))
    assert np.array_equal(np.bincount(b, minlength=5), np.bincount(a, minlength=5))
    assert not np.array_equal(a, b)


def test_whiskers_only_in_a_snout_region():
    mesh = grid_plane(8, 8, 8.0)                          # 64 faces of 1 mm²
    snout = Region("Snout_left", np.arange(16), 60.0)
    body = Region("back", np.arange(16, 64), 60.0)
    plan = plan_coat(mesh, FlatField(), CoatRequest(mm_per_unit=1.0, regions=(snout, body)))
    vibrissa = plan.type_names.index("vibrissa")
    whiskers = plan.type_id == vibrissa
    in_snout = plan.region_id == 0
    assert whiskers.sum() == round(0.02 * in_snout.sum())
    assert np.all(in_snout[whiskers])
    share = np.bincount(plan.type_id[~in_snout], minlength=5) / (~in_snout).sum()
    np.testing.assert_allclose(share[:4], [0.023, 0.244, 0.019, 0.715], atol=0.005)


def test_overrides_change_a_type_and_add_one_limited_to_a_region():
    mesh = grid_plane(8, 8, 8.0)
    regions = (Region("tail", np.arange(8), 60.0),)
    request = CoatRequest(mm_per_unit=1.0, regions=regions, hair_types={
        "guard": {"lengthMean": 20.0, "lengthStdDev": 0.0, "color": (1.0, 0.0, 1.0)},
        "zigzag": {"bends": 6},
        "spike": {"fraction": 0.5, "lengthMean": 3.0, "diameterMean": 100.0, "regions": "tail"}})
    coat = grow_coat(mesh, AxisField(mesh, axis=(1.0, 0.0, 0.0)), request)
    assert coat.type_names[-1] == "spike"
    spike = coat.type_id == coat.type_names.index("spike")
    assert spike.sum() == round(0.5 * (coat.region_id == 0).sum())
    assert np.all(coat.region_id[spike] == 0)
    ends = np.cumsum(coat.curve_vertex_counts)
    guard = np.flatnonzero(coat.type_id == 0)
    seg = np.linalg.norm(np.diff(coat.points.astype(np.float64), axis=0), axis=1)
    seg[ends[:-1] - 1] = 0.0
    length = np.add.reduceat(np.append(seg, 0.0), ends - coat.curve_vertex_counts)
    np.testing.assert_allclose(length[guard], 20.0, rtol=1e-4)
    np.testing.assert_array_equal(coat.type_colors[0], [1.0, 0.0, 1.0])
    zigzag = coat.type_id == coat.type_names.index("zigzag")
    assert np.all(coat.curve_vertex_counts[zigzag] == 8)    # exactly 6 bends: 7 pieces, 8 points


def test_grass_has_its_own_types():
    types = resolve_types("grass")
    assert {t.name for t in types} == {"blade", "fine", "stem"}
    assert sum(t.fraction for t in types) == pytest.approx(1.0)
    mesh = grid_plane(4, 4, 1.0)                          # 1 m² in scene metres
    request = CoatRequest(preset="grass", mm_per_unit=1000.0, lift_angle=70.0)
    coat = grow_coat(mesh, AxisField(mesh, axis=(1.0, 0.0, 0.0)), request)
    assert coat.n_hairs == 30000
    assert set(coat.type_names) == {"blade", "fine", "stem"}
    assert coat.widths.max() < 0.01                       # blades a few mm wide, in metres


@pytest.mark.parametrize("overrides, message", [
    ({"guard": {"colour": 1.0}}, "unknown field"),
    ({"new": {"fraction": 0.1}}, "needs lengthMean and diameterMean"),
    ({"guard": {"tipTaper": 1.5}}, "hairtype:guard:tipTaper is 1.5; it must be a number in 0..1"),
    ({"zigzag": {"bends": 20}}, r"hairtype:zigzag:bends is 20; it must be an integer in 0\.\.12"),
    ({n: {"fraction": 0.0} for n in ("guard", "awl", "auchene", "zigzag")}, "no hair type"),
])
def test_bad_hair_types_are_clear_errors(overrides, message):
    with pytest.raises(ConstraintError, match=message):
        resolve_types("mouse", overrides)


def test_unknown_preset():
    with pytest.raises(ConstraintError, match="hairfield:preset is 'cat'; it must be one of mouse, grass"):
        resolve_types("cat")
