"""Shots that reach their meshes through composition (issue #4, item 1)."""

import hashlib

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import usd_hairfield
from usd_hairfield import authoring
from usd_hairfield.schema import tokens
from usd_scenes import define_mesh, new_stage, read_curves


def make_asset(path, name="Body", count=200):
    """An asset with ``/Asset/<name>``: a tetrahedron-like closed mesh with a source and a sink."""
    from meshes import icosphere_arrays

    points, faces = icosphere_arrays(1)
    stage = new_stage(path)
    root = UsdGeom.Xform.Define(stage, "/Asset")
    stage.SetDefaultPrim(root.GetPrim())
    prim = define_mesh(stage, f"/Asset/{name}", points, np.full(len(faces), 3), faces.ravel())
    authoring.apply_hair_field(prim, count=count)
    authoring.set_vertex_constraints(prim, {0: -1.0, 3: 1.0})
    stage.GetRootLayer().Save()
    return path


def digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir() if p.is_file()}


def test_references_payloads_variants_and_inactive_prims(tmp_path):
    make_asset(tmp_path / "asset.usda")
    make_asset(tmp_path / "prop.usda", name="Prop")
    shot = new_stage(tmp_path / "shot.usda")
    shot.SetStartTimeCode(1001)
    shot.SetEndTimeCode(1010)
    world = UsdGeom.Xform.Define(shot, "/Shot")
    shot.SetDefaultPrim(world.GetPrim())
    char = UsdGeom.Xform.Define(shot, "/Shot/Char")
    char.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    char.GetPrim().GetReferences().AddReference("./asset.usda")
    loaded = shot.DefinePrim("/Shot/Loaded")
    loaded.GetPayloads().AddPayload("./prop.usda")
    switch = shot.DefinePrim("/Shot/Switch")
    variants = switch.GetVariantSets().AddVariantSet("look")
    for name in ("bald", "furry"):
        variants.AddVariant(name)
    variants.SetVariantSelection("furry")
    with variants.GetVariantEditContext():
        shot.DefinePrim("/Shot/Switch/Furry").GetReferences().AddReference("./asset.usda")
    off = shot.DefinePrim("/Shot/Off")
    off.GetReferences().AddReference("./asset.usda")
    off.SetActive(False)
    shot.GetRootLayer().Save()
    before = digests(tmp_path)

    result = usd_hairfield.process(tmp_path / "shot.usda")
    assert sorted(m.mesh_path for m in result.meshes) == [
        "/Shot/Char/Body", "/Shot/Loaded/Prop", "/Shot/Switch/Furry/Body"]
    assert {k: v for k, v in digests(tmp_path).items() if k in before} == before

    hair = Sdf.Layer.FindOrOpen(str(result.hair_layer))
    for path in ("/Shot", "/Shot/Char", "/Shot/Char/Body", "/Shot/Switch", "/Shot/Switch/Furry"):
        assert hair.GetPrimAtPath(path).specifier == Sdf.SpecifierOver, path
    assert hair.GetPrimAtPath("/Shot/Off") is None
    assert hair.pseudoRoot.GetInfo("startTimeCode") == 1001
    assert hair.pseudoRoot.GetInfo("defaultPrim") == "Shot"

    groomed = Usd.Stage.Open(str(result.groomed_layer))
    assert groomed.GetStartTimeCode() == 1001 and groomed.GetEndTimeCode() == 1010
    assert groomed.GetDefaultPrim().GetPath() == Sdf.Path("/Shot")
    body = groomed.GetPrimAtPath("/Shot/Char/Body")
    assert body.GetRelationship(tokens.OUTPUT).GetTargets() == [Sdf.Path("/Shot/Char/Body_hair")]
    cache = UsdGeom.XformCache()
    assert Gf.IsClose(cache.GetLocalToWorldTransform(groomed.GetPrimAtPath("/Shot/Char/Body_hair")),
                      cache.GetLocalToWorldTransform(body), 1e-9)
    data = read_curves(result.groomed_layer, "/Shot/Char/Body_hair/curves")
    assert len(data["counts"]) == 200


def test_instanced_meshes_are_skipped_with_a_warning(tmp_path, caplog):
    make_asset(tmp_path / "asset.usda")
    shot = new_stage(tmp_path / "crowd.usda")
    for i in range(2):
        prim = shot.DefinePrim(f"/Crowd/Char{i}")
        prim.GetReferences().AddReference("./asset.usda")
        prim.SetInstanceable(True)
    plain = shot.DefinePrim("/Crowd/Hero")
    plain.GetReferences().AddReference("./asset.usda")
    shot.GetRootLayer().Save()
    result = usd_hairfield.process(tmp_path / "crowd.usda")
    assert [m.mesh_path for m in result.meshes] == ["/Crowd/Hero/Body"]
    assert "instance" in caplog.text and "/Crowd/Char0" in caplog.text


def test_an_asset_exported_by_another_dcc(tmp_path, caplog):
    """Z-up, metres, quads and an n-gon, indexed faceVarying st and normals, two separate pieces."""
    stage = new_stage(tmp_path / "export.usda", up_axis="Z", meters_per_unit=1.0)
    # Piece one: a 3 × 2 quad strip on z = 0 whose last cell is a pentagon (an extra point on its top).
    points = [(x * 0.1, y * 0.1, 0.0) for y in range(3) for x in range(4)] + [(0.25, 0.22, 0.0)]
    counts = [4, 4, 4, 4, 4, 5]
    indices = [0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 4, 5, 9, 8, 5, 6, 10, 9, 6, 7, 11, 12, 10]
    # Piece two: a separate quad, 1 m away.
    points += [(1.0, 0, 0), (1.1, 0, 0), (1.1, 0.1, 0), (1.0, 0.1, 0)]
    counts.append(4)
    indices += [13, 14, 15, 16]
    prim = define_mesh(stage, "/Export/geo/body", points, counts, indices)
    primvars = UsdGeom.PrimvarsAPI(prim)
    uv_values = np.asarray(points)[:, :2]
    st = primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    st.Set(uv_values.astype(np.float32))
    st.SetIndices(Vt.IntArray(indices))
    normals = primvars.CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.faceVarying)
    normals.Set(np.tile([0.0, 0.0, 1.0], (len(indices), 1)).astype(np.float32))
    authoring.apply_hair_field(prim, count=800, lift_angle=30.0)
    authoring.set_edge_constraints(prim, [((0, 1), 1.0), ((1, 2), 1.0), ((13, 14), 1.0)])
    stage.GetRootLayer().Save()

    result = usd_hairfield.process(tmp_path / "export.usda")
    assert "WARNING" not in caplog.text and "no constraints" not in caplog.text
    data = read_curves(result.groomed_layer, "/Export/geo/body_hair/curves")
    assert len(data["counts"]) == 800
    assert data["st"].min() >= -1e-6 and data["st"].max() <= 1.1 + 1e-6
    directions = data["hairfield:rootDirection"].astype(float)
    assert np.abs(directions[:, 2]).max() < 1e-5  # tangent to the z = 0 skin
    assert np.median(directions[:, 0]) > 0.95  # along +x, as both pieces are combed
    roots = data["points"][data["starts"]]
    # st of each root = its position (the UVs were laid out as x, y)
    assert np.allclose(data["st"], roots[:, :2], atol=1e-5)
    widths = data["widths"] * 1e6  # metres → µm
    assert 5 <= widths.min() and widths.max() <= 150
