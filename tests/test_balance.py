"""Closed pieces whose sources and sinks, or vortices, do not balance are named in a warning (SPEC §12)."""

import numpy as np
from pxr import UsdGeom

import usd_hairfield
from meshes import icosphere_arrays
from test_cli import grid_asset
from usd_hairfield import authoring
from usd_hairfield.cli import main
from usd_scenes import define_mesh, new_stage


def two_balls(path, vertex=None, face=None):
    """Two icospheres in one mesh ``/Ball`` (pieces #0 and #1; the second starts at point 42)."""
    points, faces = icosphere_arrays(1, 1.0)
    both = np.concatenate([points, points + [3.0, 0.0, 0.0]])
    stage = new_stage(path)
    prim = define_mesh(stage, "/Ball", both, np.full(2 * len(faces), 3),
                       np.concatenate([faces, faces + len(points)]).ravel())
    stage.SetDefaultPrim(prim)
    authoring.apply_hair_field(prim, count=40)
    authoring.set_vertex_constraints(prim, vertex or {0: -1.0, 41: 1.0, 42: -1.0, 83: 1.0})
    if face:
        authoring.set_face_constraints(prim, face)
    stage.GetRootLayer().Save()
    return path


def warnings_of(path, capsys):
    assert main(["process", str(path), "-q"]) == 0
    process = [line for line in capsys.readouterr().err.splitlines() if "balance" in line]
    listed = [str(p) for p in usd_hairfield.validate(path, include_usd=False)]
    return process, [line for line in listed if "Balance" in line]


def test_balanced_pieces_get_no_warning(tmp_path, capsys):
    assert warnings_of(two_balls(tmp_path / "a.usda"), capsys) == ([], [])


def test_a_lone_sink_names_the_piece_and_the_excess(tmp_path, capsys):
    path = two_balls(tmp_path / "a.usda", vertex={0: -1.0, 41: 1.0, 83: 0.5})
    process, listed = warnings_of(path, capsys)
    words = "the sources and sinks of closed piece #1 (point 42) do not balance: an excess of +0.5 (sinks"
    assert len(process) == 1 and process[0].startswith("usdhair: warning: /Ball: " + words), process
    assert len(listed) == 1 and listed[0].startswith("warning: /Ball: " + words), listed


def test_an_unpaired_vortex_is_named_too(tmp_path, capsys):
    path = two_balls(tmp_path / "a.usda", face={3: 1.0})
    process, listed = warnings_of(path, capsys)
    assert len(process) == len(listed) == 1
    assert "the vortices of closed piece #0 (point 0) do not balance: an excess of +1" in process[0]
    assert "(counter-clockwise vortices exceed the rest)" in listed[0]


def test_a_paired_vortex_and_an_open_piece_are_fine(tmp_path, capsys):
    path = two_balls(tmp_path / "a.usda", face={3: 1.0, 70: -1.0})
    assert warnings_of(path, capsys) == ([], [])
    stage, prim = grid_asset(tmp_path / "grid.usda", constrain=False)
    authoring.set_vertex_constraints(prim, {10: 1.0})          # a lone sink on an open sheet drains out
    stage.GetRootLayer().Save()
    assert warnings_of(tmp_path / "grid.usda", capsys) == ([], [])
