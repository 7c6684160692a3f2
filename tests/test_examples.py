"""The paper's four example assets: Table 1 simplex counts, Table 2 hair counts, constraints, the mouse."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from usd_hairfield.mesh.topology import build_trimesh
from usd_hairfield import authoring
from usd_hairfield.schema import tokens
from pxr import Usd, UsdGeom

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "paper"

# The paper's Table 1 (vertices, edges, triangles) and Table 2 (hairs), typed in again on purpose.
TABLES = {
    "kappa0_plane.usda": ((4, 5, 2), 5_766),
    "kappa1_icosphere.usda": ((42, 120, 80), 76_800),
    "kappa2_sphere.usda": ((482, 1_440, 960), 121_152),
    "kappa3_mouse.usda": ((846, 2_532, 1_688), 224_339),
}
REGIONS = {"neck": 73.8, "shoulder": 69.6, "back": 63.2, "legs": 61.5, "belly": 59.6}


def _builder():
    spec = importlib.util.spec_from_file_location("build_examples", EXAMPLES / "build_examples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _mesh(name: str):
    stage = Usd.Stage.Open(str(EXAMPLES / name))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert len(meshes) == 1
    return stage, meshes[0]


def _trimesh(prim):
    mesh = UsdGeom.Mesh(prim)
    return build_trimesh(np.asarray(mesh.GetPointsAttr().Get(), float),
                         np.asarray(mesh.GetFaceVertexCountsAttr().Get()),
                         np.asarray(mesh.GetFaceVertexIndicesAttr().Get()))


@pytest.mark.parametrize("name", sorted(TABLES))
def test_counts_match_the_papers_tables(name):
    (n_vertices, n_edges, n_triangles), n_hairs = TABLES[name]
    stage, prim = _mesh(name)
    mesh = _trimesh(prim)
    assert (mesh.n_points, mesh.n_edges, len(mesh.triangles)) == (n_vertices, n_edges, n_triangles)
    assert set(UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get()) == {3}
    assert mesh.dropped_triangles == 0
    assert prim.HasAPI(tokens.HAIR_FIELD_API)
    assert prim.GetAttribute(tokens.COUNT).Get() == n_hairs
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    assert stage.GetDefaultPrim().IsA(UsdGeom.Xform) and prim.GetParent() == stage.GetDefaultPrim()


def test_plane_follows_one_edge_and_opposes_the_other():
    _, prim = _mesh("kappa0_plane.usda")
    points = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get())
    constraints = authoring.get_edge_constraints(prim)
    assert [value for _, value in constraints] == [1.0, -1.0]
    # Both ask for the same flow: the direction each one wants is +X.
    for (a, b), value in constraints:
        wanted = value * (points[b] - points[a])
        assert wanted / np.linalg.norm(wanted) == pytest.approx([1, 0, 0])


def test_icosphere_vortices_sit_on_the_poles():
    _, prim = _mesh("kappa1_icosphere.usda")
    mesh = _trimesh(prim)
    faces = authoring.get_face_constraints(prim)
    assert sorted(faces[faces != 0]) == [-1.0, 1.0]
    centre = mesh.points[mesh.triangles].mean(axis=1)
    centre /= np.linalg.norm(centre, axis=1, keepdims=True)
    assert centre[np.flatnonzero(faces > 0)[0]] == pytest.approx([0, 1, 0], abs=1e-6)
    assert centre[np.flatnonzero(faces < 0)[0]] == pytest.approx([0, -1, 0], abs=1e-6)
    assert np.linalg.norm(mesh.points, axis=1) == pytest.approx(1.0, abs=1e-6)


def test_sphere_source_at_the_top_and_sink_at_the_bottom():
    _, prim = _mesh("kappa2_sphere.usda")
    points = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get())
    vertex = authoring.get_vertex_constraints(prim)
    assert np.count_nonzero(vertex) == 2
    assert vertex[np.argmax(points[:, 1])] == -1.0 and vertex[np.argmin(points[:, 1])] == 1.0


def _edge_crosses_triangle(points, edges, triangles, chunk=200):
    """How many (edge, triangle) pairs without a shared point intersect (Möller–Trumbore)."""
    crossings = 0
    p0, p1, p2 = (points[triangles[:, k]] for k in range(3))
    e1, e2 = p1 - p0, p2 - p0
    for start in range(0, len(edges), chunk):  # chunks of edges bound the memory of the pair table
        edge = edges[start:start + chunk]
        origin = points[edge[:, 0]][:, None]
        ray = (points[edge[:, 1]] - points[edge[:, 0]])[:, None]
        h = np.cross(ray, e2)
        det = np.einsum("ijk,jk->ij", h, e1)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
        s = origin - p0
        u = np.einsum("ijk,ijk->ij", s, h) * inv
        q = np.cross(s, e1)
        v = np.einsum("ijk,ijk->ij", np.broadcast_to(ray, q.shape), q) * inv
        t = np.einsum("jk,ijk->ij", e2, q) * inv
        shares = (edge[:, None, :, None] == triangles[None, :, None, :]).any(axis=(2, 3))
        hit = ok & ~shares & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
        crossings += int(hit.sum())
    return crossings


def test_mouse_is_a_closed_consistently_wound_embedded_surface_of_mouse_size():
    _, prim = _mesh("kappa3_mouse.usda")
    mesh = _trimesh(prim)
    uses = np.bincount(mesh.tri_edges.ravel(), minlength=mesh.n_edges)
    assert (uses == 2).all()
    signs = np.bincount(mesh.tri_edges.ravel(), weights=mesh.tri_edge_sign.ravel(), minlength=mesh.n_edges)
    assert (signs == 0).all()  # each edge once in each direction: consistent winding
    p = mesh.points[mesh.triangles]
    volume = np.einsum("ij,ij->", p[:, 0], np.cross(p[:, 1], p[:, 2])) / 6
    assert 20 < volume < 80  # cm³, right-handed = outward; a ~25 g mouse is ~25 cm³
    size = mesh.points.max(axis=0) - mesh.points.min(axis=0)
    assert 9 <= size[0] <= 11 and 2 < size[1] < 5 and 2 < size[2] < 5  # cm, nose to tail stub
    assert _edge_crosses_triangle(mesh.points, mesh.edges, mesh.triangles) == 0


def test_mouse_source_at_nose_sink_at_tail():
    _, prim = _mesh("kappa3_mouse.usda")
    points = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get())
    vertex = authoring.get_vertex_constraints(prim)
    assert np.count_nonzero(vertex) == 2
    assert vertex[np.argmax(points[:, 0])] == -1.0  # the nose is the +X tip
    assert vertex[np.argmin(points[:, 0])] == 1.0


def test_mouse_regions_partition_the_body_with_claxtons_densities():
    _, prim = _mesh("kappa3_mouse.usda")
    mesh = UsdGeom.Mesh(prim)
    subsets = UsdGeom.Subset.GetGeomSubsets(mesh, UsdGeom.Tokens.face, tokens.REGION_FAMILY)
    found = {s.GetPrim().GetName(): s for s in subsets}
    assert set(found) == set(REGIONS)
    faces = []
    for name, subset in found.items():
        assert subset.GetPrim().HasAPI(tokens.REGION_API)
        assert subset.GetPrim().GetAttribute(tokens.REGION_DENSITY).Get() == pytest.approx(REGIONS[name])
        indices = np.asarray(subset.GetIndicesAttr().Get())
        assert len(indices) > 40, name
        faces.append(indices)
    assert np.array_equal(np.sort(np.concatenate(faces)), np.arange(1_688))


def test_mouse_has_face_varying_uvs_in_the_unit_square():
    _, prim = _mesh("kappa3_mouse.usda")
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
    assert primvar.GetInterpolation() == UsdGeom.Tokens.faceVarying
    st = np.asarray(primvar.ComputeFlattened()).reshape(-1, 3, 2)
    assert st.shape == (1_688, 3, 2)
    assert st.min() >= 0 and st.max() <= 1
    # Away from the two poles every UV triangle keeps the surface's orientation: the pelt is not folded.
    e1, e2 = st[:, 1] - st[:, 0], st[:, 2] - st[:, 0]
    signed = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    indices = np.asarray(UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    at_pole = np.isin(indices, [0, 845]).any(axis=1)
    assert np.mean(signed[~at_pole] * np.sign(np.median(signed[~at_pole])) > 0) > 0.99


def test_builder_regenerates_the_committed_files_identically(tmp_path):
    written = _builder().build_all(tmp_path)
    assert sorted(p.name for p in written) == sorted(TABLES)
    for path in written:
        assert path.read_bytes() == (EXAMPLES / path.name).read_bytes(), path.name
