"""End to end: a USD file on disk → usdhair process → the layers of SPEC §5, read back with pxr."""

import hashlib
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

import usd_hairfield
from usd_hairfield.groom.presets import MOUSE
from usd_hairfield import authoring
from usd_hairfield.schema import tokens
from usd_scenes import define_mesh, new_stage, read_curves, sphere_asset


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def processed_sphere(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sphere")
    source = sphere_asset(folder / "ball.usda", count=4000)
    before = digest(source)
    result = usd_hairfield.process(source)
    return source, before, result


def test_outputs_are_named_and_laid_out_as_the_spec_says(processed_sphere):
    source, before, result = processed_sphere
    assert result.hair_layer == source.with_name("ball.hair.usdc")
    assert result.groomed_layer == source.with_name("ball.groomed.usda")
    assert digest(source) == before, "the input must never be modified"
    groomed = Sdf.Layer.FindOrOpen(str(result.groomed_layer))
    assert list(groomed.subLayerPaths) == ["./ball.hair.usdc", "./ball.usda"]
    hair = Sdf.Layer.FindOrOpen(str(result.hair_layer))
    assert hair.GetPrimAtPath("/World").specifier == Sdf.SpecifierOver
    assert hair.GetPrimAtPath("/World/Ball").specifier == Sdf.SpecifierOver
    assert hair.GetPrimAtPath("/World/Ball_hair").specifier == Sdf.SpecifierDef
    assert hair.GetPrimAtPath("/World/Ball_hair").typeName == "Xform"
    assert hair.pseudoRoot.GetInfo("metersPerUnit") == 0.01
    assert hair.pseudoRoot.GetInfo("upAxis") == "Y"
    stage = Usd.Stage.Open(str(result.groomed_layer))
    rel = stage.GetPrimAtPath("/World/Ball").GetRelationship(tokens.OUTPUT)
    assert rel.GetTargets() == [Sdf.Path("/World/Ball_hair")]
    guides = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Ball_hair/field"))
    assert guides.GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")


def test_curves_carry_every_primvar_with_one_value_per_hair(processed_sphere):
    _, _, result = processed_sphere
    data = read_curves(result.groomed_layer, "/World/Ball_hair/curves")
    hairs = len(data["counts"])
    assert hairs == 4000
    assert data["curves"].GetTypeAttr().Get() == "linear"
    assert data["curves"].GetWrapAttr().Get() == "nonperiodic"
    assert len(data["widths"]) == len(data["points"]) == data["counts"].sum()
    assert data["curves"].GetWidthsInterpolation() == "vertex"
    for name in ("hairType", "hairTypeId", "hairfield:rootFace", "hairfield:rootTriangle",
                 "hairfield:rootBarycentric", "hairfield:rootDirection", "displayColor"):
        assert len(data[name]) == hairs, name
        assert data[name + ":interpolation"] == "uniform", name
    assert set(data["hairType"]) <= {"guard", "awl", "auchene", "zigzag"}
    # hairType and displayColor are indexed by the type id: every curve's name and colour is its type's.
    names = np.array(["guard", "awl", "auchene", "zigzag"], dtype=object)
    assert np.array_equal(data["hairType"], names[data["hairTypeId"]])
    colors = np.array([{t.name: t.color for t in MOUSE}[name] for name in names], dtype=np.float32)
    assert np.allclose(data["displayColor"], colors[data["hairTypeId"]])
    assert np.isfinite(data["points"]).all() and np.isfinite(data["widths"]).all()
    extent = np.asarray(data["curves"].GetExtentAttr().Get())
    assert np.all(extent[0] <= data["points"].min(0)) and np.all(extent[1] >= data["points"].max(0))


def test_every_root_sits_on_its_bound_triangle(processed_sphere):
    _, _, result = processed_sphere
    data = read_curves(result.groomed_layer, "/World/Ball_hair/curves")
    mesh = UsdGeom.Mesh(data["stage"].GetPrimAtPath("/World/Ball"))
    points = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64)
    corners = data["hairfield:rootTriangle"].astype(np.int64)
    weights = data["hairfield:rootBarycentric"].astype(np.float64)
    roots = np.einsum("hc,hcd->hd", weights, points[corners])
    assert np.allclose(weights.sum(1), 1.0, atol=1e-5) and weights.min() >= -1e-6
    assert np.abs(data["points"][data["starts"]] - roots).max() < 1e-5
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    assert np.array_equal(np.sort(indices[data["hairfield:rootFace"]], 1), np.sort(corners, 1))


def test_source_to_sink_flows_along_the_meridians(processed_sphere):
    _, _, result = processed_sphere
    data = read_curves(result.groomed_layer, "/World/Ball_hair/curves")
    roots = data["points"][data["starts"]].astype(np.float64)
    direction = data["hairfield:rootDirection"].astype(np.float64)
    normal = roots / np.linalg.norm(roots, axis=1, keepdims=True)
    axis = np.array(data["stage"].GetPrimAtPath("/World/Ball").GetCustomDataByKey("poleAxis"))
    south = -axis + (normal @ axis)[:, None] * normal
    keep = np.linalg.norm(south, axis=1) > 0.2  # away from the poles, where the meridian is undefined
    south = south[keep] / np.linalg.norm(south[keep], axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.sum(direction[keep] * south, 1), -1, 1)))
    assert np.median(angle) < 2.0
    assert np.allclose(np.linalg.norm(direction, axis=1), 1.0, atol=1e-5)
    assert np.abs(np.sum(direction * normal, 1)).max() < 0.05  # tangent to the skin


def test_hair_xform_carries_the_meshs_animated_transform_and_hair_follows_deforming_skin(tmp_path):
    from meshes import icosphere_arrays

    points, faces = icosphere_arrays(2)
    stage = new_stage(tmp_path / "anim.usda")
    parent = UsdGeom.Xform.Define(stage, "/Rig")
    parent.AddTranslateOp().Set(Gf.Vec3d(5, 0, 0))
    prim = define_mesh(stage, "/Rig/Skin", points, np.full(len(faces), 3), faces.ravel())
    spin = UsdGeom.Xformable(prim).AddRotateZOp()
    spin.Set(0.0, 1)
    spin.Set(90.0, 3)
    attr = UsdGeom.Mesh(prim).GetPointsAttr()
    frames = {1: points, 2: points * [1.0, 1.0, 1.5], 3: points * [2.0, 1.0, 1.0] + [0, 1, 0]}
    for time, pose in frames.items():
        attr.Set(pose.astype(np.float32), time)
    authoring.apply_hair_field(prim, count=500)
    authoring.set_vertex_constraints(prim, {0: -1.0, 3: 1.0})
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(3)
    stage.GetRootLayer().Save()

    result = usd_hairfield.process(tmp_path / "anim.usda")
    out = Usd.Stage.Open(str(result.groomed_layer))
    hair_xform = UsdGeom.Xformable(out.GetPrimAtPath("/Rig/Skin_hair"))
    assert hair_xform.GetTimeSamples() == [1.0, 3.0]
    mesh_xform = UsdGeom.Xformable(out.GetPrimAtPath("/Rig/Skin"))
    for time in (1, 2, 3):
        assert Gf.IsClose(hair_xform.ComputeLocalToWorldTransform(time),
                          mesh_xform.ComputeLocalToWorldTransform(time), 1e-9)
    curves = UsdGeom.BasisCurves(out.GetPrimAtPath("/Rig/Skin_hair/curves"))
    assert curves.GetPointsAttr().GetTimeSamples() == [1.0, 2.0, 3.0]
    assert curves.GetExtentAttr().GetTimeSamples() == [1.0, 2.0, 3.0]
    data = read_curves(result.groomed_layer, "/Rig/Skin_hair/curves")
    corners = data["hairfield:rootTriangle"].astype(np.int64)
    weights = data["hairfield:rootBarycentric"].astype(np.float64)
    for time, pose in frames.items():
        hair_points = np.asarray(curves.GetPointsAttr().Get(time))
        roots = np.einsum("hc,hcd->hd", weights, pose[corners])
        assert np.abs(hair_points[data["starts"]] - roots).max() < 1e-4, time
    assert np.isfinite(hair_points).all()


def test_jobs_and_chunks_do_not_change_a_single_byte(tmp_path, monkeypatch):
    from meshes import icosphere_arrays
    from usd_hairfield.io import hair_prim

    points, faces = icosphere_arrays(2)
    stage = new_stage(tmp_path / "two.usda")
    for name, offset in (("A", 0.0), ("B", 3.0)):
        prim = define_mesh(stage, f"/Two/{name}", points + [offset, 0, 0], np.full(len(faces), 3),
                           faces.ravel())
        authoring.apply_hair_field(prim, count=3500, seed=7)
        authoring.set_vertex_constraints(prim, {0: -1.0, 5: 1.0})
    stage.GetRootLayer().Save()
    monkeypatch.setattr(hair_prim, "CHUNK_HAIRS", 1000)
    one = usd_hairfield.process(tmp_path / "two.usda", tmp_path / "one" / "two.hair.usdc", jobs=1)
    two = usd_hairfield.process(tmp_path / "two.usda", tmp_path / "two" / "two.hair.usdc", jobs=2)
    assert one.hair_layer.read_bytes() == two.hair_layer.read_bytes()
    layer = Sdf.Layer.FindOrOpen(str(one.hair_layer))
    assert [c.name for c in layer.GetPrimAtPath("/Two/A_hair").nameChildren] == [
        "curves_0000", "curves_0001", "curves_0002", "curves_0003", "curves_proxy", "field"]
    again = usd_hairfield.process(tmp_path / "two.usda", tmp_path / "one" / "two.hair.usdc", jobs=1)
    assert again.hair_layer.read_bytes() == two.hair_layer.read_bytes()


def test_one_large_chunk_grown_in_pieces_by_two_workers_is_the_same(tmp_path, monkeypatch):
    from usd_hairfield.pipeline import parallel

    source = sphere_asset(tmp_path / "ball.usda", count=6000)
    monkeypatch.setattr(parallel, "MIN_PARALLEL_HAIRS", 1000)
    one = usd_hairfield.process(source, tmp_path / "one" / "ball.hair.usdc", jobs=1)
    two = usd_hairfield.process(source, tmp_path / "two" / "ball.hair.usdc", jobs=2)
    assert one.hair_layer.read_bytes() == two.hair_layer.read_bytes()


def test_many_chunks_grown_by_two_workers_are_the_same(tmp_path, monkeypatch):
    from usd_hairfield.io import hair_prim
    from usd_hairfield.pipeline import parallel

    source = sphere_asset(tmp_path / "ball.usda", count=6000)
    monkeypatch.setattr(parallel, "MIN_PARALLEL_HAIRS", 1000)
    monkeypatch.setattr(hair_prim, "CHUNK_HAIRS", 1000)
    one = usd_hairfield.process(source, tmp_path / "one" / "ball.hair.usdc", jobs=1)
    two = usd_hairfield.process(source, tmp_path / "two" / "ball.hair.usdc", jobs=2)
    assert one.hair_layer.read_bytes() == two.hair_layer.read_bytes()
    layer = Sdf.Layer.FindOrOpen(str(two.hair_layer))
    names = [c.name for c in layer.GetPrimAtPath("/World/Ball_hair").nameChildren]
    assert len([n for n in names if n.startswith("curves_0")]) == 6


def uv_grid_asset(path, *, with_st=True):
    """A 4 × 4 quad grid in z = 0 with vertex ``st`` = (x, y) / 4 and an edge constraint along +x."""
    xs, ys = np.meshgrid(np.arange(5.0), np.arange(5.0), indexing="xy")
    points = np.stack([xs.ravel(), ys.ravel(), np.zeros(25)], 1)
    i, j = np.meshgrid(np.arange(4), np.arange(4), indexing="xy")
    v0 = (j * 5 + i).ravel()
    quads = np.stack([v0, v0 + 1, v0 + 6, v0 + 5], 1)
    stage = new_stage(path, up_axis="Z")
    prim = define_mesh(stage, "/Grid", points, np.full(16, 4), quads.ravel())
    if with_st:
        UsdGeom.PrimvarsAPI(prim).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                UsdGeom.Tokens.vertex).Set(points[:, :2] / 4.0)
    authoring.apply_hair_field(prim, count=400, direction_map_resolution=64)
    authoring.set_edge_constraints(prim, [((5, 6), 1.0), ((16, 17), 1.0)])
    stage.GetRootLayer().Save()
    return path


def test_baked_direction_map_is_written_beside_the_hair_and_resolves(tmp_path):
    import OpenImageIO as oiio

    source = uv_grid_asset(tmp_path / "grid.usda")
    result = usd_hairfield.process(source, tmp_path / "out" / "grid.hair.usdc", bake_maps=True)
    assert (tmp_path / "out" / "textures" / "Grid_direction.exr").is_file()
    stage = Usd.Stage.Open(str(result.groomed_layer))
    asset = stage.GetPrimAtPath("/Grid").GetAttribute(tokens.DIRECTION_MAP).Get()
    assert asset.path == "./textures/Grid_direction.exr"
    assert asset.resolvedPath and Path(asset.resolvedPath).samefile(
        tmp_path / "out" / "textures" / "Grid_direction.exr")
    image = oiio.ImageBuf(asset.resolvedPath)
    assert (image.spec().width, image.spec().height, image.spec().nchannels) == (64, 64, 4)
    pixels = image.get_pixels(oiio.FLOAT)
    # The field runs along +x on a grid whose u is x: T = +x, so R ≈ 1, G ≈ 0 over the whole map.
    inside = pixels[..., 3] > 0.5
    assert np.median(pixels[..., 0][inside]) > 0.99
    data = read_curves(result.groomed_layer, "/Grid_hair/curves")
    assert data["st"].shape == (400, 2) and data["st"].min() >= 0 and data["st"].max() <= 1


def test_a_mesh_without_st_still_grows_hair_and_warns(tmp_path, caplog):
    source = uv_grid_asset(tmp_path / "grid.usda", with_st=False)
    result = usd_hairfield.process(source, bake_maps=True)
    assert result.meshes[0].hairs == 400 and result.meshes[0].direction_map is None
    assert "/Grid: no direction map baked because it has no primvars:st" in caplog.text
    assert not (tmp_path / "textures").exists()


def test_a_painted_density_map_thins_the_coat(tmp_path):
    import OpenImageIO as oiio

    source = uv_grid_asset(tmp_path / "grid.usda")
    painted = np.zeros((64, 64, 1), dtype=np.float32)
    painted[:, 24:] = 1.0  # bald for u < 0.375, full density beyond
    image = oiio.ImageBuf(oiio.ImageSpec(64, 64, 1, "uint8"))
    image.set_pixels(oiio.ROI(0, 64, 0, 64, 0, 1, 0, 1), painted)
    assert image.write(str(tmp_path / "density.png")), image.geterror()
    stage = Usd.Stage.Open(str(source))
    authoring.apply_hair_field(stage.GetPrimAtPath("/Grid"), count=0, density=1.0,
                               density_map="./density.png")
    stage.GetRootLayer().Save()
    result = usd_hairfield.process(source)
    data = read_curves(result.groomed_layer, "/Grid_hair/curves")
    x = data["points"][data["starts"]][:, 0]
    assert np.count_nonzero(x < 1.0) == 0  # the bald quarter (the grid's first column, u < 0.25)
    assert np.count_nonzero(x > 2.0) > 3 * np.count_nonzero((x > 1.0) & (x < 2.0))
    # 1 hair/mm² on the 20 mm × 40 mm at full density, plus half of the 10 mm ramp column
    assert abs(len(x) - (800 + 200)) < 0.05 * 1000


def test_mip_mapped_tx_beside_the_map(tmp_path):
    import OpenImageIO as oiio

    source = uv_grid_asset(tmp_path / "grid.usda")
    usd_hairfield.process(source, bake_maps=True, make_tx=True, map_format="png")
    tx = tmp_path / "textures" / "Grid_direction.tx"
    png = tmp_path / "textures" / "Grid_direction.png"
    assert oiio.ImageBuf(str(tx)).nmiplevels == 7  # 64 × 64 down to 1 × 1
    # The .tx's top level holds the PNG's own pixels (8-bit, so exactly).
    np.testing.assert_array_equal(oiio.ImageBuf(str(tx)).get_pixels(oiio.UINT8),
                                  oiio.ImageBuf(str(png)).get_pixels(oiio.UINT8))


def test_threaded_growth_gives_the_same_bytes(tmp_path, monkeypatch):
    from usd_hairfield.pipeline import parallel

    source = sphere_asset(tmp_path / "ball.usda", count=3000)
    monkeypatch.setattr(parallel, "MIN_THREADED_HAIRS", 100)
    monkeypatch.setattr(parallel, "GROW_THREADS", 1)
    one = usd_hairfield.process(source, tmp_path / "one" / "ball.hair.usdc")
    monkeypatch.setattr(parallel, "GROW_THREADS", 3)
    three = usd_hairfield.process(source, tmp_path / "three" / "ball.hair.usdc")
    assert one.hair_layer.read_bytes() == three.hair_layer.read_bytes()


def test_a_small_coat_is_solved_by_the_small_mesh_backend_as_the_sparse_solver_would(tmp_path, monkeypatch):
    # A mouse-sized sphere takes the dense split (numpy only: no scipy start-up); the hairs it gives
    # point where those of the sparse solver (here the direct LU) point, to rounding.
    from usd_hairfield.field import solve

    source = sphere_asset(tmp_path / "ball.usda", level=3, count=2000)
    chosen = []
    choose = solve.choose_method
    monkeypatch.setattr(solve, "choose_method", lambda mesh, constraints: chosen.append(
        choose(mesh, constraints)) or chosen[-1])
    small = usd_hairfield.process(source, tmp_path / "small" / "ball.hair.usdc")
    monkeypatch.setattr(solve, "DENSE_MAX_UNKNOWNS", 0)
    large = usd_hairfield.process(source, tmp_path / "large" / "ball.hair.usdc")
    assert chosen == ["dense", "direct"]
    dense, sparse = (read_curves(result.hair_layer, "/World/Ball_hair/curves") for result in (small, large))
    assert np.array_equal(dense["hairfield:rootTriangle"], sparse["hairfield:rootTriangle"])
    assert np.abs(dense["hairfield:rootDirection"] - sparse["hairfield:rootDirection"]).max() < 1e-5
    assert np.abs(dense["points"] - sparse["points"]).max() < 1e-5
