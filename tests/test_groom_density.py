"""Densities from regions, the density primvar and the preset; hard and blended region borders."""

import numpy as np
import pytest

from meshes import grid_plane
from usd_hairfield.errors import ConstraintError
from usd_hairfield.groom import CoatRequest, DensityPrimvar, Region, estimate_hairs, plan_coat
from usd_hairfield.mesh.topology import build_trimesh


class FlatField:
    """A stand-in tangent field on the z = 0 plane: +x everywhere."""

    def directions(self, mesh, tri, bary):
        return np.tile([1.0, 0.0, 0.0], (len(tri), 1))

    def normals(self, mesh, tri, bary):
        return np.tile([0.0, 0.0, 1.0], (len(tri), 1))


def strip(nx=80, ny=20, length=40.0, width=10.0):
    """A ``length × width`` plane (scene unit = 1 mm) split at x = length / 2 into regions a and b."""
    square = grid_plane(nx, ny, 1.0)
    mesh = build_trimesh(square.points * [length, width, 1.0], square.face_vertex_counts,
                         square.face_vertex_indices)
    centre_x = (np.arange(mesh.n_faces) % nx + 0.5) * length / nx
    regions = (Region("a", np.flatnonzero(centre_x < length / 2), 20.0),
               Region("b", np.flatnonzero(centre_x >= length / 2), 60.0))
    return mesh, regions


def profile(mesh, plan, edges, width=10.0):
    """Achieved hairs/mm² in bins along x of a strip ``width`` mm wide."""
    roots = np.einsum("ij,ijk->ik", plan.root_barycentric, mesh.points[mesh.triangles[plan.root_triangle]])
    counts, _ = np.histogram(roots[:, 0], bins=edges)
    return counts / (np.diff(edges) * width)


def test_hard_border_without_blend():
    mesh, regions = strip()
    plan = plan_coat(mesh, FlatField(), CoatRequest(mm_per_unit=1.0, regions=regions, seed=1))
    assert plan.n_hairs == 20 * 200 + 60 * 200
    left, right = profile(mesh, plan, np.array([18.5, 20.0, 21.5]))
    assert left == pytest.approx(20.0, rel=0.15) and right == pytest.approx(60.0, rel=0.1)


def test_blend_gives_a_smooth_ramp_of_the_blend_width():
    mesh, regions = strip(80, 40, 40.0, 20.0)
    plan = plan_coat(mesh, FlatField(), CoatRequest(mm_per_unit=1.0, regions=regions, seed=1,
                                                    region_blend=8.0))
    assert plan.n_hairs == pytest.approx(32000, rel=0.03)
    far = profile(mesh, plan, np.array([2.0, 14.0, 26.0, 38.0]), width=20.0)
    assert far[0] == pytest.approx(20.0, rel=0.05) and far[2] == pytest.approx(60.0, rel=0.05)
    # Known answer: a disk kernel of radius 4 mm over a straight step gives the semicircle CDF.
    edges = np.arange(15.0, 25.01, 1.0)
    t = np.clip((np.linspace(edges[:-1], edges[1:], 51) - 20.0) / 4.0, -1.0, 1.0)
    cdf = 0.5 + (t * np.sqrt(1.0 - t * t) + np.arcsin(t)) / np.pi
    expected = 20.0 + 40.0 * cdf.mean(axis=0)
    achieved = profile(mesh, plan, edges, width=20.0)
    np.testing.assert_allclose(achieved, expected, atol=4.0)      # 10 % of the 40 hairs/mm² step


@pytest.mark.parametrize("interpolation", ["vertex", "faceVarying"])
def test_vertex_density_varies_smoothly(interpolation):
    mesh = grid_plane(10, 10, 10.0)                       # 10 × 10 mm
    x = mesh.points[:, 0] if interpolation == "vertex" else mesh.points[mesh.face_vertex_indices, 0]
    values = 10.0 + 8.0 * x                               # 10 → 90 hairs/mm² across x
    request = CoatRequest(mm_per_unit=1.0, density=DensityPrimvar(values, interpolation), seed=2)
    plan = plan_coat(mesh, FlatField(), request)
    assert plan.n_hairs == pytest.approx(50.0 * 100.0, abs=1)
    roots = np.einsum("ij,ijk->ik", plan.root_barycentric, mesh.points[mesh.triangles[plan.root_triangle]])
    counts, _ = np.histogram(roots[:, 0], bins=np.arange(0.0, 10.01, 2.0))
    np.testing.assert_allclose(counts / 20.0, 10.0 + 8.0 * np.arange(1.0, 10.0, 2.0), rtol=0.08)


def test_density_order_regions_then_primvar_then_preset():
    mesh = grid_plane(4, 4, 4.0)                          # 16 faces of 1 mm²
    primvar = DensityPrimvar(np.array([5.0]), "constant")
    region = (Region("r", np.arange(4), 50.0),)
    assert estimate_hairs(mesh, CoatRequest(mm_per_unit=1.0)) == round(16 * 63.2)
    assert estimate_hairs(mesh, CoatRequest(mm_per_unit=1.0, density=primvar)) == 80
    assert estimate_hairs(mesh, CoatRequest(mm_per_unit=1.0, density=primvar, regions=region)) == 200 + 60
    # scene units in cm: 10 mm per unit gives 100× the area in mm²
    assert estimate_hairs(mesh, CoatRequest(mm_per_unit=10.0, density=primvar)) == 8000


@pytest.mark.parametrize("primvar, message", [
    (DensityPrimvar(np.array([1.0, 2.0]), "uniform"), "has 2 values but uniform interpolation needs 16"),
    (DensityPrimvar(np.array([-1.0]), "constant"), r"has 1 negative densities \(min -1\)"),
    (DensityPrimvar(np.array([np.nan]), "constant"), r"has 1 non-finite \(NaN or inf\) values, first at element 0"),
])
def test_bad_density_primvar_is_a_clear_error(primvar, message):
    mesh = grid_plane(4, 4, 4.0)
    with pytest.raises(ConstraintError, match=message):
        plan_coat(mesh, FlatField(), CoatRequest(mm_per_unit=1.0, density=primvar))


def test_bad_regions_are_clear_errors():
    mesh = grid_plane(4, 4, 4.0)
    with pytest.raises(ConstraintError, match="faces outside 0..15"):
        plan_coat(mesh, FlatField(), CoatRequest(regions=(Region("x", np.array([16]), 1.0),)))
    with pytest.raises(ConstraintError, match=r"hairfield:density of region 'x' is negative \(-1\); it must be a number >= 0 hairs/mm²"):
        plan_coat(mesh, FlatField(), CoatRequest(regions=(Region("x", np.array([1]), -1.0),)))


def test_zero_density_everywhere_with_a_count_is_an_error():
    mesh = grid_plane(4, 4, 4.0)
    request = CoatRequest(count=10, density=DensityPrimvar(np.array([0.0]), "constant"))
    with pytest.raises(ConstraintError, match="zero everywhere"):
        plan_coat(mesh, FlatField(), request)
    assert plan_coat(mesh, FlatField(), CoatRequest(density=request.density)).n_hairs == 0
