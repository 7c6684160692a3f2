"""The authoring API: settings, constraints as vertex pairs, regions and hair types, read back through
the pipeline's reader (``mesh.read``), so what is written is what the pipeline sees."""

from __future__ import annotations

import re

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, Vt

from usd_hairfield.errors import ConstraintError, InputError
from usd_hairfield.mesh.read import read_hair_types, read_mesh_input, read_regions
from usd_hairfield.mesh.topology import half_edges
from usd_hairfield import authoring
from usd_hairfield.schema import tokens
from usd_hairfield.schema.plugin import register_plugin

register_plugin()

# A 2 × 2 grid of quads, wound counter-clockwise seen from +z:
#   6 — 7 — 8
#   | 2 | 3 |
#   3 — 4 — 5
#   | 0 | 1 |
#   0 — 1 — 2
GRID_QUADS = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]]
CUBE_QUADS = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]


def _define_mesh(stage, path, points, quads) -> Usd.Prim:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, dtype=np.float32)))
    mesh.CreateFaceVertexCountsAttr([len(q) for q in quads])
    mesh.CreateFaceVertexIndicesAttr([i for q in quads for i in q])
    return mesh.GetPrim()


@pytest.fixture
def stage():
    return Usd.Stage.CreateInMemory()


@pytest.fixture
def grid(stage):
    points = [(x, y, 0.0) for y in range(3) for x in range(3)]
    return _define_mesh(stage, "/World/Grid", points, GRID_QUADS)


@pytest.fixture
def cube(stage):
    points = [(x, y, z) for z in (0, 1) for x, y in ((0, 0), (1, 0), (1, 1), (0, 1))]
    return _define_mesh(stage, "/World/Cube", points, CUBE_QUADS)


def _raw(prim, name) -> np.ndarray:
    return np.asarray(UsdGeom.Primvar(prim.GetAttribute(name)).ComputeFlattened(), dtype=np.float64)


# apply_hair_field ---------------------------------------------------------------------------------

def test_apply_hair_field_authors_typed_settings(grid):
    assert authoring.apply_hair_field(grid, preset="grass", count=5000, seed=7, lift_angle=35.0,
                                      edge_weight=4, bake_direction_map=True,
                                      direction_map_resolution=512, density=61.5) == grid
    assert grid.HasAPI(tokens.HAIR_FIELD_API)
    expected = {tokens.PRESET: ("token", "grass"), tokens.COUNT: ("int", 5000), tokens.SEED: ("int", 7),
                tokens.LIFT_ANGLE: ("float", 35.0), tokens.EDGE_WEIGHT: ("float", 4.0),
                tokens.BAKE_DIRECTION_MAP: ("bool", True),
                tokens.DIRECTION_MAP_RESOLUTION: ("int", 512)}
    for name, (type_name, value) in expected.items():
        attr = grid.GetAttribute(name)
        assert attr.HasAuthoredValue() and attr.Get() == value, name
        assert str(attr.GetTypeName()) == type_name
    # Not given: left to the schema's fallback.
    assert not grid.GetAttribute(tokens.LENGTH_SCALE).HasAuthoredValue()
    density = UsdGeom.Primvar(grid.GetAttribute(tokens.DENSITY_PRIMVAR))
    assert density.GetInterpolation() == UsdGeom.Tokens.constant
    assert list(density.Get()) == pytest.approx([61.5])
    read = read_mesh_input(grid)
    assert (read.params.preset, read.params.count, read.params.lift_angle) == ("grass", 5000, 35.0)


def test_apply_hair_field_refuses_a_non_mesh(stage):
    xform = stage.DefinePrim("/World/Rig", "Xform")
    with pytest.raises(InputError, match="Mesh prims only") as caught:
        authoring.apply_hair_field(xform, count=10)
    assert "/World/Rig" in str(caught.value)
    assert not xform.HasAPI(tokens.HAIR_FIELD_API)


@pytest.mark.parametrize("settings, problem", [
    (dict(preset="poodle"), "hairfield:preset is 'poodle'; it must be one of mouse, grass"),
    (dict(count=-1), "hairfield:count is negative (-1); it must be an integer in 0..2147483647"),
    (dict(count=2.5), "hairfield:count is 2.5"),
    (dict(lift_angle=120.0), "(0, 90] degrees"),
    (dict(bake_direction_map="yes"), "True or False"),
    (dict(length_scale=0.0), "> 0"),
])
def test_apply_hair_field_refuses_bad_values_and_authors_nothing(grid, settings, problem):
    with pytest.raises(InputError, match=re.escape(problem)) as caught:
        authoring.apply_hair_field(grid, seed=3, **settings)
    assert "/World/Grid" in str(caught.value)
    assert not grid.HasAPI(tokens.HAIR_FIELD_API)
    assert not grid.GetAttribute(tokens.SEED)


# Vertex and face constraints ------------------------------------------------------------------------

def test_vertex_constraints_round_trip(grid):
    authoring.set_vertex_constraints(grid, {0: -2.0, 8: 1.5})
    expected = np.zeros(9)
    expected[[0, 8]] = [-2.0, 1.5]
    np.testing.assert_allclose(authoring.get_vertex_constraints(grid), expected, atol=1e-7)
    assert grid.HasAPI(tokens.HAIR_FIELD_API)
    assert UsdGeom.Primvar(grid.GetAttribute(tokens.VERTEX_CONSTRAINT)).GetInterpolation() == "vertex"
    # A full array replaces the dict's values.
    authoring.set_vertex_constraints(grid, np.arange(9.0))
    np.testing.assert_allclose(authoring.get_vertex_constraints(grid), np.arange(9.0))


def test_constraints_on_an_animated_mesh(grid):
    points = UsdGeom.Mesh(grid).GetPointsAttr()
    rest = np.asarray(points.Get(), dtype=np.float32)
    points.Clear()
    for frame in (1.0, 2.0):
        points.Set(Vt.Vec3fArray.FromNumpy(rest * frame), frame)
    authoring.set_vertex_constraints(grid, {4: 1.0})
    np.testing.assert_allclose(authoring.get_vertex_constraints(grid), np.eye(9)[4])


def test_face_constraints_round_trip(grid):
    authoring.set_face_constraints(grid, {3: 1.0})
    np.testing.assert_allclose(authoring.get_face_constraints(grid), [0, 0, 0, 1.0])
    assert UsdGeom.Primvar(grid.GetAttribute(tokens.FACE_CONSTRAINT)).GetInterpolation() == "uniform"


@pytest.mark.parametrize("setter, values, problem", [
    (authoring.set_vertex_constraints, {9: 1.0}, "out of range"),
    (authoring.set_vertex_constraints, np.ones(8), "vertexConstraint has 8 values but vertex interpolation needs 9"),
    (authoring.set_vertex_constraints, {0: float("nan")}, "finite"),
    (authoring.set_face_constraints, {-1: 1.0}, "out of range"),
    (authoring.set_face_constraints, np.ones(5), "faceConstraint has 5 values but uniform interpolation needs 4"),
])
def test_constraints_of_the_wrong_size_are_refused(grid, setter, values, problem):
    with pytest.raises(ConstraintError, match=problem) as caught:
        setter(grid, values)
    assert caught.value.prim == "/World/Grid"


def test_an_indexed_primvar_is_replaced_and_read_flattened(grid):
    primvar = UsdGeom.PrimvarsAPI(grid).CreatePrimvar(tokens.VERTEX_CONSTRAINT, Sdf.ValueTypeNames.FloatArray,
                                                       UsdGeom.Tokens.vertex)
    primvar.Set([0.0, 3.0])
    primvar.SetIndices(Vt.IntArray([0, 1, 0, 0, 0, 0, 0, 0, 1]))
    np.testing.assert_allclose(authoring.get_vertex_constraints(grid), [0, 3, 0, 0, 0, 0, 0, 0, 3])
    authoring.set_vertex_constraints(grid, {4: -1.0})
    assert not UsdGeom.Primvar(grid.GetAttribute(tokens.VERTEX_CONSTRAINT)).IsIndexed()
    np.testing.assert_allclose(authoring.get_vertex_constraints(grid), np.eye(9)[4] * -1.0)


# Edge constraints ---------------------------------------------------------------------------------

def test_interior_edge_in_both_directions(grid):
    # Edge 4–5 is shared by face 1 (half-edge 5 → 4, face-vertex 6) and face 3 (4 → 5, face-vertex 12).
    authoring.set_edge_constraints(grid, [((4, 5), 1.0)])
    raw = _raw(grid, tokens.EDGE_CONSTRAINT)
    assert np.flatnonzero(raw).tolist() == [12] and raw[12] == 1.0
    assert authoring.get_edge_constraints(grid) == [((4, 5), 1.0)]

    authoring.set_edge_constraints(grid, [((5, 4), 1.0)])
    raw = _raw(grid, tokens.EDGE_CONSTRAINT)
    assert np.flatnonzero(raw).tolist() == [6] and raw[6] == 1.0
    assert authoring.get_edge_constraints(grid) == [((4, 5), -1.0)]


def test_boundary_edge_has_one_half_edge(grid):
    # Edge 0–1 only runs 0 → 1 (face 0, face-vertex 0): the pair (1, 0) is stored there negated.
    authoring.set_edge_constraints(grid, {(1, 0): 2.0})
    raw = _raw(grid, tokens.EDGE_CONSTRAINT)
    assert np.flatnonzero(raw).tolist() == [0] and raw[0] == -2.0
    assert authoring.get_edge_constraints(grid) == [((0, 1), -2.0)]
    assert UsdGeom.Primvar(grid.GetAttribute(tokens.EDGE_CONSTRAINT)).GetInterpolation() == "faceVarying"


def test_a_pair_that_is_not_an_edge_is_refused(grid):
    authoring.set_edge_constraints(grid, [((4, 5), 1.0)])
    for pairs in ([((0, 4), 1.0)], [((3, 3), 1.0)], [((0, 1), 1.0), ((2, 99), 1.0)]):
        with pytest.raises(ConstraintError, match="not edges of the mesh") as caught:
            authoring.set_edge_constraints(grid, pairs)
        assert str(caught.value).startswith("/World/Grid: ")
    with pytest.raises(ConstraintError, match=r"edge \(0, 1\) is given more than once"):
        authoring.set_edge_constraints(grid, [((0, 1), 1.0), ((1, 0), 1.0)])
    # Refused calls leave the previous constraints alone.
    assert authoring.get_edge_constraints(grid) == [((4, 5), 1.0)]


def test_edge_weights_round_trip_and_fall_back_to_the_default(grid):
    authoring.apply_hair_field(grid, edge_weight=3.0)
    authoring.set_edge_constraints(grid, [((1, 4), 0.5), ((8, 7), -1.0)], weights=[2.0, 6.0])
    assert authoring.get_edge_constraints(grid, with_weights=True) == [((1, 4), 0.5, 2.0),
                                                                       ((7, 8), 1.0, 6.0)]
    assert UsdGeom.Primvar(grid.GetAttribute(tokens.EDGE_WEIGHT_PRIMVAR)).GetInterpolation() == "faceVarying"
    authoring.set_edge_constraints(grid, [((1, 4), 0.5)])
    assert authoring.get_edge_constraints(grid, with_weights=True) == [((1, 4), 0.5, 3.0)]
    with pytest.raises(ConstraintError, match="weights"):
        authoring.set_edge_constraints(grid, [((1, 4), 0.5)], weights=[-1.0])


def test_every_edge_of_a_cube_round_trips(cube):
    rng = np.random.default_rng(0)
    edges = sorted({tuple(sorted((q[k], q[(k + 1) % 4]))) for q in CUBE_QUADS for k in range(4)})
    assert len(edges) == 12
    flip = rng.random(12) < 0.5
    values = np.round(rng.uniform(0.25, 2.0, 12), 2)
    given = [((b, a) if f else (a, b), float(v)) for (a, b), f, v in zip(edges, flip, values)]
    authoring.set_edge_constraints(cube, given)
    # A closed mesh has both half-edges of every edge: each value sits on the one running as given.
    assert np.count_nonzero(_raw(cube, tokens.EDGE_CONSTRAINT)) == 12
    read = authoring.get_edge_constraints(cube)
    assert [pair for pair, _ in read] == edges
    np.testing.assert_allclose([v for _, v in read], np.where(flip, -values, values), rtol=1e-6)


def test_both_half_edges_authored_by_hand_are_averaged(grid):
    # A painting tool may write an edge on both half-edges: one along = the other against.
    raw = np.zeros(16)
    raw[12], raw[6] = 1.0, -3.0   # 4 → 5 along by 1, 5 → 4 against by 3: 4 → 5 by 2 on average
    UsdGeom.PrimvarsAPI(grid).CreatePrimvar(tokens.EDGE_CONSTRAINT, Sdf.ValueTypeNames.FloatArray,
                                            UsdGeom.Tokens.faceVarying).Set(Vt.FloatArray(raw.tolist()))
    assert authoring.get_edge_constraints(grid) == [((4, 5), 2.0)]


def test_half_edges_follow_each_face_winding():
    tail, head = half_edges([3, 4], [0, 1, 2, 2, 1, 3, 4])
    assert tail.tolist() == [0, 1, 2, 2, 1, 3, 4]
    assert head.tolist() == [1, 2, 0, 1, 3, 4, 2]


# Regions and hair types ----------------------------------------------------------------------------

def test_regions(grid):
    back = authoring.add_region(grid, "back", [1, 0], 63.2)
    authoring.add_region(grid, "belly", [3], 59.6)
    assert isinstance(back, UsdGeom.Subset) and back.GetPrim().GetPath() == "/World/Grid/back"
    assert back.GetPrim().HasAPI(tokens.REGION_API)
    assert back.GetElementTypeAttr().Get() == UsdGeom.Tokens.face
    mesh = UsdGeom.Mesh(grid)
    assert UsdGeom.Subset.GetFamilyType(mesh, tokens.REGION_FAMILY) == UsdGeom.Tokens.nonOverlapping
    regions = {r.name: (r.faces.tolist(), r.density) for r in read_regions(grid, 4)}
    assert regions == {"back": ([0, 1], pytest.approx(63.2)), "belly": ([3], pytest.approx(59.6))}

    with pytest.raises(ConstraintError, match="shares 1 face"):
        authoring.add_region(grid, "neck", [2, 3], 73.8)
    authoring.add_region(grid, "back", [0, 1, 2], 70.0)   # redefining replaces
    regions = {r.name: (r.faces.tolist(), r.density) for r in read_regions(grid, 4)}
    assert regions["back"] == ([0, 1, 2], pytest.approx(70.0))
    assert UsdGeom.Subset.ValidateFamily(mesh, UsdGeom.Tokens.face, tokens.REGION_FAMILY)[0]


@pytest.mark.parametrize("name, faces, density, error", [
    ("legs", [4], 60.0, ConstraintError),
    ("legs", [], 60.0, ConstraintError),
    ("legs", [0], -1.0, InputError),
    ("two words", [0], 60.0, InputError),
])
def test_bad_regions_are_refused(grid, name, faces, density, error):
    with pytest.raises(error) as caught:
        authoring.add_region(grid, name, faces, density)
    assert caught.value.prim == "/World/Grid"


def test_hair_types(grid):
    authoring.set_hair_type(grid, "guard", fraction=0.023, length_mean=9.5, bends=0, tip_taper=0.2)
    authoring.set_hair_type(grid, "zigzag", bends=4, bend_angle=90, color=(0.8, 0.6, 0.3))
    assert grid.GetAppliedSchemas() == ["HairTypeAPI:guard", "HairTypeAPI:zigzag"]
    zigzag_bends = grid.GetAttribute(tokens.hair_type_attr("zigzag", "bends"))
    assert str(zigzag_bends.GetTypeName()) == "int" and zigzag_bends.Get() == 4
    assert tuple(grid.GetAttribute(tokens.hair_type_attr("zigzag", tokens.HAIR_TYPE_COLOR)).Get()) == \
        pytest.approx((0.8, 0.6, 0.3))
    assert read_hair_types(grid) == {
        "guard": {"fraction": pytest.approx(0.023), "lengthMean": 9.5, "bends": 0, "tipTaper": pytest.approx(0.2)},
        "zigzag": {"bends": 4, "bendAngle": 90.0, "color": pytest.approx((0.8, 0.6, 0.3))}}
    with pytest.raises(InputError, match="cannot apply HairTypeAPI"):
        authoring.set_hair_type(grid, "two words", fraction=0.5)
    with pytest.raises(InputError, match=re.escape("hairtype:awl:tipTaper is 1.5; it must be a number in 0..1")):
        authoring.set_hair_type(grid, "awl", tip_taper=1.5)
    assert "HairTypeAPI:awl" not in grid.GetAppliedSchemas()


def test_hair_type_shape_fields_and_regions(grid):
    authoring.set_hair_type(grid, "spike", length_mean=3.0, diameter_mean=100.0, length_std_dev=0.5,
                            diameter_std_dev=10.0, bends=1, bends_max=3, droop=12.0,
                            regions=["Tail", "snout"])
    assert read_hair_types(grid)["spike"] == {
        "lengthMean": 3.0, "diameterMean": 100.0, "lengthStdDev": 0.5, "diameterStdDev": 10.0,
        "bends": 1, "bendsMax": 3, "droop": 12.0, "regions": ("Tail", "snout")}
    with pytest.raises(InputError, match=re.escape("hairtype:spike:bendsMax is 13; it must be an "
                                                   "integer in 0..12")):
        authoring.set_hair_type(grid, "spike", bends_max=13)


def test_hair_type_on_a_non_mesh_is_refused(stage):
    sphere = stage.DefinePrim("/World/Ball", "Sphere")
    with pytest.raises(InputError, match="/World/Ball"):
        authoring.set_hair_type(sphere, "guard", fraction=1.0)
