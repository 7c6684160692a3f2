"""Comb strokes (SPEC §11): laid on the skin, they pull the field their way at any resolution."""

from dataclasses import replace

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

import usd_hairfield
from meshes import icosphere
from test_cli import files, one_line_error
from usd_hairfield import authoring
from usd_hairfield.cli import main
from usd_hairfield.field import FieldConstraints, solve_field
from usd_hairfield.field.combs import project_combs
from usd_hairfield.io.guides import COMB
from usd_hairfield.mesh.closest import nearest_on_mesh
from usd_hairfield.mesh.params import DEFAULT_COMB_WEIGHT
from usd_scenes import read_curves, sphere_asset

QUARTER = np.radians(np.linspace(0.0, 90.0, 40))
#: A quarter of the equator, 2 % above the unit sphere, across the poles' flow.
STROKE = 1.02 * np.stack([np.cos(QUARTER), np.sin(QUARTER), np.zeros_like(QUARTER)], axis=1)


def angles(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def barycentric(mesh, triangle, q):
    a, b, c = (mesh.points[mesh.triangles[triangle]][:, k] for k in range(3))
    gram = np.stack([np.stack([np.einsum("ij,ij->i", u, v) for v in (b - a, c - a)], -1) for u in (b - a, c - a)], -2)
    rhs = np.stack([np.einsum("ij,ij->i", u, q - a) for u in (b - a, c - a)], -1)
    v, w = np.linalg.solve(gram, rhs[..., None])[..., 0].T
    return np.clip(np.stack([1 - v - w, v, w], axis=1), 0.0, 1.0)


def sphere_field(level, comb_weight):
    """Directions at fixed probe points of a unit sphere with a unit source (north) and sink (south)."""
    mesh = icosphere(level, 1.0)
    vertex = np.zeros(mesh.n_points)
    vertex[np.argmax(mesh.points[:, 2])], vertex[np.argmin(mesh.points[:, 2])] = -1.0, 1.0
    constraints = replace(FieldConstraints.none(mesh.n_points, len(mesh.triangles), mesh.n_edges), vertex=vertex)
    if comb_weight:
        combs = project_combs(mesh, [STROKE], comb_weight)
        constraints = replace(constraints, comb_value=combs.edge_value, comb_weight=combs.edge_weight)
    field = solve_field(mesh, constraints)
    triangle, on_skin = nearest_on_mesh(mesh, PROBES)
    return field.directions(mesh, triangle, barycentric(mesh, triangle, on_skin))


rng = np.random.default_rng(3)
PROBES = rng.normal(size=(2500, 3))
PROBES /= np.linalg.norm(PROBES, axis=1, keepdims=True)
PROBES = PROBES[np.abs(PROBES[:, 2]) < 0.95]
LONGITUDE = np.arctan2(PROBES[:, 1], PROBES[:, 0])
#: Within 5 % of the sphere's size (its bounding box diagonal, 2√3) of the stroke, away from its ends.
NEAR = (np.abs(PROBES[:, 2]) < 0.05 * 2 * np.sqrt(3)) & (LONGITUDE > np.radians(10)) & (LONGITUDE < np.radians(80))
ALONG = np.stack([-np.sin(LONGITUDE), np.cos(LONGITUDE), np.zeros_like(LONGITUDE)], axis=1)
CAPS = np.abs(PROBES[:, 2]) > 0.5


@pytest.fixture(scope="module")
def fields():
    weight = DEFAULT_COMB_WEIGHT
    return {"coarse": sphere_field(3, weight), "fine": sphere_field(5, weight), "none": sphere_field(3, 0.0)}


def test_the_same_stroke_gives_the_same_field_on_642_and_10242_vertices(fields):
    difference = angles(fields["coarse"], fields["fine"])
    assert np.median(difference) < 1.0 and np.percentile(difference, 95) < 4.0
    # ... and the stroke does change the field (the comparison could fail).
    assert np.median(angles(fields["coarse"][NEAR], fields["none"][NEAR])) > 60.0


def test_next_to_a_stroke_the_field_follows_it_even_across_a_source_and_sink(fields):
    for name in ("coarse", "fine"):
        off = angles(fields[name][NEAR], ALONG[NEAR])
        assert np.median(off) < 10.0 and np.percentile(off, 95) < 20.0, name
    south = np.stack([PROBES[:, 0] * PROBES[:, 2], PROBES[:, 1] * PROBES[:, 2], PROBES[:, 2] ** 2 - 1], axis=1)
    south /= np.linalg.norm(south, axis=1, keepdims=True)
    assert np.median(angles(fields["fine"][CAPS], south[CAPS])) < 10.0    # far from it the poles rule


def test_a_stroke_along_the_edges_or_across_them_combs_alike():
    mesh = icosphere(3, 1.0)
    tilted = STROKE @ np.array([[1.0, 0, 0], [0, np.cos(0.3), np.sin(0.3)], [0, -np.sin(0.3), np.cos(0.3)]])
    for stroke in (STROKE, tilted):
        combs = project_combs(mesh, [stroke], 10.0)
        lengths = np.linalg.norm(np.diff(mesh.points[mesh.edges], axis=1)[:, 0], axis=1)
        # Per unit length of stroke: (2/3) W per sample stretch on three edges = 2 W × the path's length.
        assert (combs.edge_weight * lengths).sum() == pytest.approx(2 * 10.0 * np.pi / 2, rel=0.02)


def comb_ball(path, stroke_parent=None):
    """The sphere asset with the equator stroke, by add_comb or under a transformed Xform elsewhere."""
    sphere_asset(path, count=400)
    stage = Usd.Stage.Open(str(path))
    ball = stage.GetPrimAtPath("/World/Ball")
    UsdGeom.Xformable(ball).AddTranslateOp().Set((0.0, 3.0, 0.0))
    if stroke_parent is None:
        authoring.add_comb(ball, STROKE)
    else:   # the same stroke in world space, authored under a rotated, scaled and moved Xform
        group = UsdGeom.Xform.Define(stage, stroke_parent)
        group.AddTranslateOp().Set((1.0, -2.0, 0.5))
        group.AddRotateZOp().Set(30.0)
        group.AddScaleOp().Set((2.0, 2.0, 2.0))
        to_group = np.linalg.inv(np.asarray(group.ComputeLocalToWorldTransform(Usd.TimeCode.Default())))
        world = STROKE + [0.0, 3.0, 0.0]
        curve = UsdGeom.BasisCurves.Define(stage, stroke_parent + "/stroke")
        curve.CreateCurveVertexCountsAttr([len(world)])
        curve.CreatePointsAttr([Gf.Vec3f(*p) for p in world @ to_group[:3, :3] + to_group[3, :3]])
        ball.CreateRelationship("hairfield:combs").AddTarget(stroke_parent)
    stage.GetRootLayer().Save()
    return path


def test_strokes_anywhere_in_any_space_comb_the_same(tmp_path):
    near, elsewhere = tmp_path / "near" / "ball.usda", tmp_path / "far" / "ball.usda"
    near.parent.mkdir(), elsewhere.parent.mkdir()
    comb_ball(near), comb_ball(elsewhere, "/Strokes")
    directions = []
    for path in (near, elsewhere):
        assert main(["process", str(path), "-q"]) == 0
        directions.append(read_curves(path.with_name("ball.groomed.usda"), "/World/Ball_hair/curves")[
            "hairfield:rootDirection"].astype(float))
    assert np.allclose(*directions, atol=1e-4)


def test_the_guides_show_the_strokes(tmp_path):
    path = comb_ball(tmp_path / "ball.usda")
    assert main(["process", str(path), "-q"]) == 0
    guides = read_curves(tmp_path / "ball.groomed.usda", "/World/Ball_hair/field")
    orange = np.all(np.isclose(guides["displayColor"], COMB, atol=1e-6), axis=1)
    assert orange.sum() == 2                                   # the path and its arrow head
    path_points = guides["counts"][np.flatnonzero(orange)[0]]
    assert path_points > 40                                    # sampled finely along the skin


@pytest.mark.parametrize("target, words", [
    ("/World/Other", "hairfield:combs targets /World/Other, a Mesh prim with no BasisCurves below it"),
    ("/World/Nowhere", "hairfield:combs targets /World/Nowhere, which does not exist"),
])
def test_a_comb_that_is_not_a_curve_is_one_error_line(tmp_path, capsys, target, words):
    path = sphere_asset(tmp_path / "ball.usda", count=50)
    stage = Usd.Stage.Open(str(path))
    UsdGeom.Mesh.Define(stage, "/World/Other")
    stage.GetPrimAtPath("/World/Ball").CreateRelationship("hairfield:combs").AddTarget(target)
    stage.GetRootLayer().Save()
    assert main(["process", str(path)]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "ball.usda: /World/Ball: " + words in line, line
    assert files(tmp_path) == ["ball.usda"]
    assert main(["validate", str(path)]) == 1
    assert f"error: /World/Ball: {words}" in capsys.readouterr().out


def test_a_stroke_far_from_the_skin_is_a_warning_naming_it(tmp_path, capsys):
    path = sphere_asset(tmp_path / "ball.usda", count=50)
    stage = Usd.Stage.Open(str(path))
    ball = stage.GetPrimAtPath("/World/Ball")
    authoring.add_comb(ball, STROKE)
    authoring.add_comb(ball, STROKE * 2.0)
    stage.GetRootLayer().Save()
    assert main(["process", str(path), "-q"]) == 0
    warning = one_line_error(capsys.readouterr().err)
    assert warning.startswith("usdhair: warning: /World/Ball: comb stroke /World/Ball_combs/stroke_001 lies up "
                              "to 1.04 scene units from the skin"), warning
    assert warning.endswith("it combs nothing")
    assert main(["validate", str(path)]) == 0
    assert "warning: /World/Ball: comb stroke /World/Ball_combs/stroke_001" in capsys.readouterr().out


def test_add_comb_refuses_what_is_no_stroke(tmp_path):
    path = sphere_asset(tmp_path / "ball.usda", count=50)
    stage = Usd.Stage.Open(str(path))
    ball = stage.GetPrimAtPath("/World/Ball")
    with pytest.raises(usd_hairfield.InputError, match="at least two finite"):
        authoring.add_comb(ball, [(0.0, 0.0, 1.0)])
    stroke = authoring.add_comb(ball, STROKE, name="crown")
    with pytest.raises(usd_hairfield.InputError, match="cannot be named 'crown'"):
        authoring.add_comb(ball, STROKE, name="crown")
    assert list(ball.GetRelationship("hairfield:combs").GetTargets()) == [stroke.GetPath()]
    assert UsdGeom.Imageable(stroke).ComputePurpose() == UsdGeom.Tokens.guide
