"""The viewport proxy (SPEC §13): purpose render on the coat, proxyPrim to ``curves_proxy`` (purpose
proxy), an evenly spread subset of the same hairs with wider widths, one per mesh, moving with it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from scipy.spatial import cKDTree

import usd_hairfield
from usd_hairfield import authoring
from usd_hairfield.schema import tokens
from usd_scenes import define_mesh, new_stage, read_curves, sphere_asset

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "paper"

HAIRS, PROXY = 6000, 600


def _sphere(tmp_path, count=HAIRS, **settings):
    path = sphere_asset(tmp_path / "ball.usda", count=count)
    stage = Usd.Stage.Open(str(path))
    authoring.apply_hair_field(stage.GetPrimAtPath("/World/Ball"), **settings)
    stage.GetRootLayer().Save()
    return usd_hairfield.process(path)


def _by_root(data) -> dict:
    """Hair index of every root point (bytes of its float32 coordinates)."""
    return {data["points"][s].tobytes(): i for i, s in enumerate(data["starts"])}


def _hair(data, i):
    start, count = data["starts"][i], data["counts"][i]
    return data["points"][start:start + count], data["widths"][start:start + count]


def test_the_coat_is_render_purpose_and_points_at_a_proxy_of_the_same_hairs_with_wider_widths(tmp_path):
    result = _sphere(tmp_path, proxy_hairs=PROXY)
    coat = read_curves(result.hair_layer, "/World/Ball_hair/curves")
    proxy = read_curves(result.hair_layer, "/World/Ball_hair/curves_proxy")
    assert coat["curves"].GetPurposeAttr().Get() == UsdGeom.Tokens.render
    assert coat["curves"].GetProxyPrimRel().GetTargets() == [proxy["curves"].GetPath()]
    assert proxy["curves"].GetPurposeAttr().Get() == UsdGeom.Tokens.proxy
    guides = UsdGeom.Imageable(coat["stage"].GetPrimAtPath("/World/Ball_hair/field"))
    assert guides.GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    assert len(proxy["counts"]) == PROXY
    index = _by_root(coat)
    scale = HAIRS / PROXY
    for k in range(PROXY):
        points, widths = _hair(proxy, k)
        i = index[points[0].tobytes()]
        coat_points, coat_widths = _hair(coat, i)
        assert np.array_equal(points, coat_points)                  # the same hair, point for point
        assert np.allclose(widths, coat_widths * scale, rtol=1e-6)
        for name in ("hairType", "hairTypeId", "hairfield:rootFace", "hairfield:rootTriangle",
                     "hairfield:rootBarycentric", "hairfield:rootDirection", "displayColor"):
            assert np.array_equal(proxy[name][k], coat[name][i]), name
    assert np.allclose(proxy["curves"].ComputeExtent(proxy["points"], proxy["widths"]),
                       proxy["curves"].GetExtentAttr().Get())


def _nearest(points):
    return cKDTree(points).query(points, k=2)[0][:, 1]


def test_the_proxy_is_evenly_spread_over_the_whole_skin(tmp_path):
    result = _sphere(tmp_path, proxy_hairs=PROXY)
    coat = read_curves(result.hair_layer, "/World/Ball_hair/curves")
    proxy = read_curves(result.hair_layer, "/World/Ball_hair/curves_proxy")
    roots = proxy["points"][proxy["starts"]].astype(np.float64)
    spacing = _nearest(roots)
    # White noise has a nearest-neighbour coefficient of variation of 0.52; blue noise far less.
    assert spacing.std() / spacing.mean() < 0.3
    random = coat["points"][coat["starts"]][np.random.default_rng(0).choice(HAIRS, PROXY, replace=False)]
    white = _nearest(random.astype(np.float64))
    assert spacing.min() > 3 * white.min()
    # No hole: every hair of the coat has a proxy hair within two mean proxy spacings.
    gap = cKDTree(roots).query(coat["points"][coat["starts"]])[0]
    assert gap.max() < 2.0 * spacing.mean()
    # Type shares are kept about (zigzag 71.5 %, awl 24.4 %).
    share = np.bincount(proxy["hairTypeId"], minlength=4) / PROXY
    coat_share = np.bincount(coat["hairTypeId"], minlength=4) / HAIRS
    assert np.abs(share - coat_share).max() < 0.05


def test_the_proxy_covers_the_skin_about_as_much_as_the_coat(tmp_path):
    result = _sphere(tmp_path, proxy_hairs=PROXY)
    from usd_hairfield.tools.inspect_coat import inspect_stage

    report = inspect_stage(Usd.Stage.Open(str(result.groomed_layer)))["meshes"][0]
    assert report["hairs"] == HAIRS, "the proxy is not counted as hair"
    assert report["proxy"]["hairs"] == PROXY and report["proxy"]["share"] == pytest.approx(0.1)
    assert report["proxy"]["curves"] == ["/World/Ball_hair/curves_proxy"]
    assert 0.85 < report["proxy"]["cover"] < 1.15


def test_a_coat_smaller_than_the_proxy_is_its_own_proxy(tmp_path):
    result = _sphere(tmp_path, count=300)          # the default proxy (50,000) is larger
    coat = read_curves(result.hair_layer, "/World/Ball_hair/curves")
    proxy = read_curves(result.hair_layer, "/World/Ball_hair/curves_proxy")
    for key in ("points", "counts", "widths", "hairTypeId", "hairfield:rootBarycentric"):
        assert np.array_equal(coat[key], proxy[key]), key


def test_no_proxy_with_proxy_hairs_zero(tmp_path):
    result = _sphere(tmp_path, proxy_hairs=0)
    stage = Usd.Stage.Open(str(result.hair_layer))
    assert not stage.GetPrimAtPath("/World/Ball_hair/curves_proxy")
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Ball_hair/curves"))
    assert not curves.GetPurposeAttr().HasAuthoredValue()
    assert not curves.GetProxyPrimRel().GetTargets()


def test_a_chunked_coat_has_one_proxy_for_the_mesh(tmp_path, monkeypatch):
    from usd_hairfield.io import hair_prim

    monkeypatch.setattr(hair_prim, "CHUNK_HAIRS", 2500)
    result = _sphere(tmp_path, proxy_hairs=PROXY)
    stage = Usd.Stage.Open(str(result.groomed_layer))
    names = [p.GetName() for p in stage.GetPrimAtPath("/World/Ball_hair").GetChildren()]
    assert names == ["curves_0000", "curves_0001", "curves_0002", tokens.PROXY_CURVES, "field"]
    proxy_path = stage.GetPrimAtPath("/World/Ball_hair/curves_proxy").GetPath()
    for name in names[:3]:
        curves = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"/World/Ball_hair/{name}"))
        assert curves.GetPurposeAttr().Get() == UsdGeom.Tokens.render
        assert curves.GetProxyPrimRel().GetTargets() == [proxy_path]
    proxy = read_curves(result.hair_layer, "/World/Ball_hair/curves_proxy")
    assert len(proxy["counts"]) == PROXY
    # The proxy does not depend on how the coat is cut into chunks.
    monkeypatch.setattr(hair_prim, "CHUNK_HAIRS", 10**6)
    (tmp_path / "whole").mkdir()
    whole = _sphere(tmp_path / "whole", proxy_hairs=PROXY)
    again = read_curves(whole.hair_layer, "/World/Ball_hair/curves_proxy")
    assert np.array_equal(again["points"], proxy["points"])


def test_the_proxy_moves_with_a_deforming_skin(tmp_path):
    from meshes import icosphere_arrays

    points, faces = icosphere_arrays(2)
    stage = new_stage(tmp_path / "anim.usda")
    prim = define_mesh(stage, "/Skin", points, np.full(len(faces), 3), faces.ravel())
    frames = {1: points, 2: points * [1.0, 1.0, 1.5]}
    for time, pose in frames.items():
        UsdGeom.Mesh(prim).GetPointsAttr().Set(pose.astype(np.float32), time)
    authoring.apply_hair_field(prim, count=800, proxy_hairs=100)
    authoring.set_vertex_constraints(prim, {0: -1.0, 3: 1.0})
    stage.GetRootLayer().Save()
    result = usd_hairfield.process(tmp_path / "anim.usda")
    proxy = read_curves(result.hair_layer, "/Skin_hair/curves_proxy")
    assert proxy["curves"].GetPointsAttr().GetTimeSamples() == [1.0, 2.0]
    corners = proxy["hairfield:rootTriangle"].astype(np.int64)
    weights = proxy["hairfield:rootBarycentric"].astype(np.float64)
    for time, pose in frames.items():
        roots = np.asarray(proxy["curves"].GetPointsAttr().Get(time))[proxy["starts"]]
        assert np.abs(roots - np.einsum("hc,hcd->hd", weights, pose[corners])).max() < 1e-4


def test_the_proxy_is_skinned_like_the_coat(tmp_path):
    from pxr import UsdSkel
    from skel_rig import arm_rig, baked_stage

    path = arm_rig(tmp_path / "arm.usda", count=2000, frames=3)
    stage = Usd.Stage.Open(str(path))
    authoring.apply_hair_field(stage.GetPrimAtPath("/Arm/Geo/Skin"), proxy_hairs=200)
    stage.GetRootLayer().Save()
    result = usd_hairfield.process(path)
    coat = read_curves(result.groomed_layer, "/Arm/Geo/Skin_hair/curves")
    proxy = read_curves(result.groomed_layer, "/Arm/Geo/Skin_hair/curves_proxy")
    assert UsdSkel.BindingAPI(proxy["curves"].GetPrim()).GetSkeletonRel().GetTargets() == ["/Arm/Skel"]
    index = _by_root(coat)
    same = np.array([index[proxy["points"][s].tobytes()] for s in proxy["starts"]])
    baked = baked_stage(result.groomed_layer)
    for name, data in (("curves", coat), ("curves_proxy", proxy)):
        data["baked"] = np.asarray(UsdGeom.BasisCurves(baked.GetPrimAtPath(
            f"/Arm/Geo/Skin_hair/{name}")).GetPointsAttr().Get(3))
    moved = coat["baked"][coat["starts"][same]]
    assert np.abs(moved - coat["points"][coat["starts"][same]]).max() > 1.0     # the elbow bent
    assert np.allclose(proxy["baked"][proxy["starts"]], moved, atol=1e-5)


def _mouse_plan(hairs: int):
    from usd_hairfield.pipeline.jobs import read_job, solve_job
    from usd_hairfield.pipeline.options import ProcessOptions

    stage = Usd.Stage.Open(str(EXAMPLES / "kappa3_mouse.usda"))
    prim = stage.GetPrimAtPath("/Mouse/Body")
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        authoring.apply_hair_field(prim, count=hairs)
    job = read_job(prim, ProcessOptions())
    return job, solve_job(job)


def test_the_proxy_of_a_2_million_hair_coat_costs_its_own_hairs_not_a_second_coat():
    import tracemalloc

    from usd_hairfield.groom.coat import grow_chunk
    from usd_hairfield.groom.proxy import ProxyGatherer

    job, solved = _mouse_plan(2_000_000)
    mesh, field, plan = job.source.mesh, solved.tangent_field, solved.plan
    assert plan.n_hairs == 2_000_000 and len(plan.proxy_index) == 50_000
    chunk = 250_000

    def peak_of_growing(gatherer):
        tracemalloc.start()
        try:
            for start in range(0, plan.n_hairs, chunk):   # as the pipeline writes them: one at a time
                coat = grow_chunk(mesh, field, plan, start, start + chunk)
                if gatherer is not None:
                    gatherer.take(coat, start)
                del coat
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    alone = peak_of_growing(None)
    gatherer = ProxyGatherer(plan.proxy_index, plan.n_hairs)
    with_proxy = peak_of_growing(gatherer)
    proxy = gatherer.proxy()
    coat_bytes = _nbytes(grow_chunk(mesh, field, plan, 0, chunk)) * plan.n_hairs / chunk
    assert proxy.n_hairs == 50_000
    # Gathered chunk by chunk, the proxy adds its own hairs to the peak of growing the coat, never
    # a second coat (its hairs are 2.5 % of the coat's: 7 MiB of 280).
    assert with_proxy - alone < 0.05 * coat_bytes, (with_proxy, alone, coat_bytes)
    assert _nbytes(proxy) < 0.04 * coat_bytes


def _nbytes(coat) -> int:
    return sum(v.nbytes for v in vars(coat).values() if isinstance(v, np.ndarray))


def test_every_hair_is_grown_once_and_the_proxy_is_gathered_from_them(tmp_path, monkeypatch):
    from usd_hairfield.groom import coat as groom_coat
    from usd_hairfield.io import hair_prim

    grown = []
    real = groom_coat.grow_hairs

    def counting(mesh, field, plan, index):
        grown.append(len(index))
        return real(mesh, field, plan, index)

    monkeypatch.setattr(groom_coat, "grow_hairs", counting)
    monkeypatch.setattr(hair_prim, "CHUNK_HAIRS", 2500)
    _sphere(tmp_path, proxy_hairs=PROXY)
    assert sum(grown) == HAIRS
    grown.clear()
    (tmp_path / "small").mkdir()
    _sphere(tmp_path / "small", count=300)          # its own proxy: grown once in all
    assert sum(grown) == 300
