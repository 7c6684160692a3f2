"""Direction maps on UDIM layouts (SPEC §13): one map per used tile, the ``<UDIM>`` pattern on the
mesh (resolved by OIIO's TextureSystem), straddling faces warned about and baked into their
centroid's tile, a single-tile mesh named as before."""

from __future__ import annotations

import logging

import numpy as np
import OpenImageIO as oiio
from pxr import Sdf, Usd, UsdGeom

import usd_hairfield
from meshes import grid_plane
from test_maps import PlaneField, _angles_deg, _reference_frames
from usd_hairfield import authoring
from usd_hairfield.io.density_map import read_image, sample_bilinear
from usd_hairfield.io.maps import direction_map_pixels
from usd_hairfield.io.udim import tile_layout, tile_number
from usd_hairfield.tools.inspect_coat import inspect_stage
from usd_scenes import define_mesh, new_stage


def test_tile_numbers_follow_the_mari_convention():
    u = np.array([0.5, 1.5, 9.99, 0.5, 3.2])
    v = np.array([0.5, 0.5, 0.5, 1.5, 2.7])
    assert tile_number(u, v).tolist() == [1001, 1002, 1010, 1011, 1024]


def test_each_tile_of_a_two_tile_plane_holds_its_half_on_the_uv_frame():
    mesh = grid_plane(8, 4, 1.0)
    st = mesh.points[mesh.triangles][..., :2] * [2.0, 1.0]      # u in 0..2: left half 1001, right 1002
    layout = tile_layout(mesh, st)
    assert layout.tiles == (1001, 1002) and layout.is_udim
    assert len(layout.straddling) == 0 and len(layout.outside) == 0
    centre_x = mesh.points[mesh.triangles].mean(axis=1)[:, 0]
    assert np.array_equal(layout.triangle_tile, np.where(centre_x < 0.5, 1001, 1002))
    rng = np.random.default_rng(4)
    triangle = rng.integers(0, len(mesh.triangles), 3000)
    bary = rng.dirichlet(np.ones(3), len(triangle))
    field = PlaneField()
    t, b = _reference_frames(mesh, st, triangle, field.normals(mesh, triangle, bary))
    direction = field.directions(mesh, triangle, bary)
    expected = np.stack([np.einsum("hj,hj->h", direction, t), np.einsum("hj,hj->h", direction, b)], axis=1)
    root_st = np.einsum("hk,hkj->hj", bary, st[triangle])
    for tile, offset in ((1001, 0.0), (1002, 1.0)):
        pixels = direction_map_pixels(mesh, layout.tile_st(st, tile), field, 64)
        assert pixels[..., 3].all(), "the tile's half covers the whole tile"
        mine = layout.triangle_tile[triangle] == tile
        sampled = sample_bilinear(pixels, root_st[mine] - [offset, 0.0])
        assert np.median(_angles_deg(sampled[:, :2], expected[mine])) < 2.0
        assert np.allclose(np.linalg.norm(pixels[..., :2], axis=-1), 1.0, atol=1e-5)


def _strip(path):
    """Three unit quads in a row: A in tile 1001, B in 1002, C straddling 1001 | 1002 (centroid 1001)."""
    points = np.array([[x, y, 0.0] for x in range(4) for y in (0.0, 1.0)])
    faces = np.array([[0, 2, 3, 1], [2, 4, 5, 3], [4, 6, 7, 5]])
    stage = new_stage(path)
    UsdGeom.Xform.Define(stage, "/World")
    prim = define_mesh(stage, "/World/Strip", points, [4, 4, 4], faces.ravel())
    u = {0: (0.1, 0.5), 1: (1.3, 1.9), 2: (0.6, 1.2)}
    st = np.array([[[u[f][0], 0.1], [u[f][1], 0.1], [u[f][1], 0.9], [u[f][0], 0.9]] for f in range(3)])
    primvar = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                      UsdGeom.Tokens.faceVarying)
    primvar.Set(st.reshape(-1, 2).astype(np.float32))
    authoring.apply_hair_field(prim, count=300, bake_direction_map=True, direction_map_resolution=32)
    authoring.set_vertex_constraints(prim, {0: -1.0, 7: 1.0})
    stage.GetRootLayer().Save()
    return path


def test_a_udim_mesh_bakes_one_map_per_tile_behind_a_udim_pattern(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="usd_hairfield"):
        result = usd_hairfield.process(_strip(tmp_path / "strip.usda"), make_tx=True)
    maps = tmp_path / "textures"
    assert sorted(p.name for p in maps.iterdir()) == [
        "World_Strip_direction.1001.exr", "World_Strip_direction.1001.tx",
        "World_Strip_direction.1002.exr", "World_Strip_direction.1002.tx"]
    groomed = Usd.Stage.Open(str(result.groomed_layer))
    asset = groomed.GetPrimAtPath("/World/Strip").GetAttribute("hairfield:directionMap").Get()
    assert asset.path == "./textures/World_Strip_direction.<UDIM>.exr"
    assert result.meshes[0].direction_map == str(maps / "World_Strip_direction.<UDIM>.exr")
    assert inspect_stage(groomed)["meshes"][0]["directionMap"] == {
        "path": asset.path, "exists": True, "tiles": [1001, 1002]}
    textures = oiio.TextureSystem()
    pattern = str(maps / "World_Strip_direction.<UDIM>.exr")
    assert textures.is_udim(pattern)
    assert textures.resolve_udim(pattern, 0.5, 0.5) == str(maps / "World_Strip_direction.1001.exr")
    assert textures.resolve_udim(pattern, 1.5, 0.5) == str(maps / "World_Strip_direction.1002.exr")
    warning = [r.getMessage() for r in caplog.records if "straddle" in r.getMessage()]
    assert warning == ["/World/Strip: 1 face (2) of primvars:st straddle two UDIM tiles; each is baked "
                       "into the tile of its UV centroid"]
    # C is baked into 1001 only: its UVs 0.6..1.0 there, nothing of it at 1.0..1.2 in tile 1002.
    first = read_image(maps / "World_Strip_direction.1001.exr")
    second = read_image(maps / "World_Strip_direction.1002.exr")
    row = 16                                                  # v = 0.5
    column_u = (np.arange(32) + 0.5) / 32
    assert first[row, (column_u > 0.62) & (column_u < 0.98), 3].all()
    assert not second[row, column_u < 0.25, 3].any()
    assert second[row, (column_u > 0.32) & (column_u < 0.88), 3].all()


def test_a_single_tile_mesh_keeps_its_one_map_and_name(tmp_path):
    path = _strip(tmp_path / "strip.usda")
    stage = Usd.Stage.Open(str(path))
    primvar = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/Strip")).GetPrimvar("st")
    primvar.Set((np.asarray(primvar.Get()) * [0.3, 1.0]).astype(np.float32))     # all of it in 1001
    stage.GetRootLayer().Save()
    result = usd_hairfield.process(path)
    assert [p.name for p in (tmp_path / "textures").iterdir()] == ["World_Strip_direction.exr"]
    assert result.meshes[0].warnings == ()
    groomed = Usd.Stage.Open(str(result.groomed_layer))
    asset = groomed.GetPrimAtPath("/World/Strip").GetAttribute("hairfield:directionMap").Get()
    assert asset.path == "./textures/World_Strip_direction.exr"


def test_a_tile_that_cannot_be_written_leaves_no_map_behind(tmp_path):
    from usd_hairfield.errors import HairFieldError

    path = _strip(tmp_path / "strip.usda")
    (tmp_path / "textures" / "World_Strip_direction.1002.exr").mkdir(parents=True)   # in the way
    try:
        usd_hairfield.process(path)
    except HairFieldError as error:
        assert "World_Strip_direction.1002.exr" in str(error)
    else:
        raise AssertionError("the blocked tile should fail the run")
    assert sorted(p.name for p in (tmp_path / "textures").iterdir()) == ["World_Strip_direction.1002.exr"]
    assert not (tmp_path / "strip.hair.usdc").exists()
