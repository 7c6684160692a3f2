"""Point caches as value clips, --frames farm ranges and --bake-skinning (SPEC §10)."""

import hashlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

import usd_hairfield
from usd_hairfield.cli import main
from usd_hairfield.errors import InputError, OutputError
from usd_hairfield.mesh.frames import follow_skin, skin_frames
from usd_hairfield.mesh.read import read_mesh_input
from usd_hairfield import authoring
from usd_scenes import define_mesh, new_stage, read_curves
from skel_rig import arm_rig, baked_stage, root_triangles

ROOT = Path(__file__).resolve().parents[1]


def wobbling_ball(path: Path, frames: int, count: int = 1500) -> Path:
    """An icosphere point cache: frames 1 … ``frames``, stretched, sheared and moved a little more each."""
    from meshes import icosphere_arrays

    points, faces = icosphere_arrays(2)
    stage = new_stage(path)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(frames)
    prim = define_mesh(stage, "/Ball", points, np.full(len(faces), 3), faces.ravel())
    attr = UsdGeom.Mesh(prim).GetPointsAttr()
    for frame in range(1, frames + 1):
        phase = 2 * np.pi * frame / 10
        pose = points * [1 + 0.3 * np.sin(phase), 1.0, 1 - 0.2 * np.sin(phase)]
        pose[:, 0] += 0.4 * np.sin(phase) * pose[:, 1] + 0.05 * frame
        attr.Set(pose.astype(np.float32), frame)
    authoring.apply_hair_field(prim, count=count, seed=5)
    authoring.set_vertex_constraints(prim, {0: -1.0, 3: 1.0})
    stage.GetRootLayer().Save()
    return path


def digests(folder: Path) -> dict:
    """Every file written beside the input ``ball.usda``, by name."""
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != "ball.usda"}


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ball")
    source = wobbling_ball(folder / "ball.usda", 10)
    return source, usd_hairfield.process(source)


def test_point_cache_hair_follows_every_frame_from_its_clips(ball):
    source, result = ball
    clips = source.with_name("ball.hair.clips")
    assert sorted(p.name for p in clips.iterdir()) == ["ball.hair.%04d.usdc" % f for f in range(1, 11)] + [
        "manifest.usda"]
    hair = Sdf.Layer.FindOrOpen(str(result.hair_layer))
    spec = hair.GetPrimAtPath("/Ball_hair/curves")
    assert "points" not in spec.attributes and "extent" not in spec.attributes  # it would hide the clips
    assert spec.GetInfo("clips")["default"]["templateAssetPath"] == "./ball.hair.clips/ball.hair.####.usdc"
    stage = Usd.Stage.Open(str(result.groomed_layer))
    mesh = stage.GetPrimAtPath("/Ball")
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Ball_hair/curves"))
    data = read_curves(result.groomed_layer, "/Ball_hair/curves", Usd.TimeCode(1))
    rest = read_mesh_input(mesh).mesh
    # today's behaviour (every pose in the hair layer) computed the same way: the rest hair carried
    # by the skin's frame at its root
    at_rest = skin_frames(rest, root_triangles(rest, data["hairfield:rootTriangle"]), data["hairfield:rootBarycentric"])
    rest_points = data["points"]
    for frame in range(1, 11):
        pose = np.asarray(UsdGeom.Mesh(mesh).GetPointsAttr().Get(frame), dtype=np.float64)
        posed = skin_frames(rest.with_points(pose), root_triangles(rest, data["hairfield:rootTriangle"]), data["hairfield:rootBarycentric"])
        expected = follow_skin(rest_points, data["counts"], at_rest, posed)
        points = np.asarray(curves.GetPointsAttr().Get(frame))
        assert np.abs(points - expected).max() < 1e-5, frame
        roots = np.einsum("hc,hcd->hd", data["hairfield:rootBarycentric"], pose[data["hairfield:rootTriangle"]])
        assert np.abs(points[data["starts"]] - roots).max() < 1e-5
        extent = np.asarray(curves.GetExtentAttr().Get(frame))
        assert np.all(extent[0] <= points.min(0)) and np.all(extent[1] >= points.max(0))


def test_hair_layer_does_not_grow_with_the_frame_count(tmp_path):
    sizes = {}
    for frames in (10, 40):
        folder = tmp_path / str(frames)
        folder.mkdir()
        result = usd_hairfield.process(wobbling_ball(folder / "ball.usda", frames))
        sizes[frames] = result.hair_layer.stat().st_size
        assert len(list((folder / "ball.hair.clips").glob("*.usdc"))) == frames
    assert sizes[10] == sizes[40]


def test_frame_ranges_in_any_order_equal_one_full_run_byte_for_byte(tmp_path):
    full, farm = tmp_path / "full", tmp_path / "farm"
    for folder in (full, farm):
        folder.mkdir()
        wobbling_ball(folder / "ball.usda", 10)
    usd_hairfield.process(full / "ball.usda")
    for frames in ("7:10", "1:3", "4:6"):
        assert main(["process", str(farm / "ball.usda"), "--frames", frames, "--quiet"]) == 0
        hair = farm / "ball.hair.usdc"
        assert hair.read_bytes() == (full / "ball.hair.usdc").read_bytes()  # whatever frames were computed
    assert digests(farm) == digests(full)
    assert len(digests(full)) == 10 + 3  # the clips, the manifest, the hair and groomed layers


def test_frames_outside_the_stages_time_codes_are_an_error_and_nothing_is_written(tmp_path, capsys):
    source = wobbling_ball(tmp_path / "ball.usda", 10)
    assert main(["process", str(source), "--frames", "5:12"]) == 2
    assert "outside the stage's time codes 1:10" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.usda"]
    with pytest.raises(InputError, match="A:B"):
        usd_hairfield.process(source, frames="9:2")


def test_a_clip_folder_that_cannot_be_written_is_refused_before_any_work(tmp_path, capsys):
    source = wobbling_ball(tmp_path / "ball.usda", 3)
    (tmp_path / "ball.hair.clips").write_text("a file where the clip folder goes")
    assert main(["process", str(source)]) == 2
    assert "ball.hair.clips is not a writable folder" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.hair.clips", "ball.usda"]


def test_ctrl_c_during_a_range_leaves_only_whole_clip_files(tmp_path):
    source = wobbling_ball(tmp_path / "ball.usda", 40, count=20000)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.Popen([sys.executable, "-m", "usd_hairfield.cli", "process", str(source), "--quiet"],
                           env=env, stderr=subprocess.PIPE)
    clips = tmp_path / "ball.hair.clips"
    for _ in range(600):  # interrupt once a few frames are written
        if clips.is_dir() and len(list(clips.glob("ball.hair.*.usdc"))) >= 3 or run.poll() is not None:
            break
        subprocess.run(["sleep", "0.05"])
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=60)
    written = sorted(clips.glob("*"))
    assert written, err
    assert not [p for p in written if ".tmp" in p.name], "a half-written clip file was left"
    for clip in written:
        assert Sdf.Layer.FindOrOpen(str(clip)) is not None
    if run.returncode != 0:
        assert not (tmp_path / "ball.hair.usdc").exists()


def test_bake_skinning_writes_rigged_hair_as_clips_without_a_skel_binding(tmp_path):
    source = arm_rig(tmp_path / "arm.usda", count=800, frames=3)
    result = usd_hairfield.process(source, bake_skinning=True)
    stage = Usd.Stage.Open(str(result.groomed_layer))
    curves = stage.GetPrimAtPath("/Arm/Geo/Skin_hair/curves")
    assert not curves.HasAPI("SkelBindingAPI")
    assert sorted(p.name for p in (tmp_path / "arm.hair.clips").glob("*.usdc")) == [
        "arm.hair.0001.usdc", "arm.hair.0002.usdc", "arm.hair.0003.usdc"]
    baked = baked_stage(result.groomed_layer)  # USD's skinning of the mesh (the hair has no binding)
    data = read_curves(result.groomed_layer, "/Arm/Geo/Skin_hair/curves", Usd.TimeCode(1))
    skin = UsdGeom.Mesh(baked.GetPrimAtPath("/Arm/Geo/Skin"))
    hair = UsdGeom.BasisCurves(baked.GetPrimAtPath("/Arm/Geo/Skin_hair/curves"))
    for frame in (1, 2, 3):
        pose = np.asarray(skin.GetPointsAttr().Get(frame), dtype=np.float64)
        roots = np.einsum("hc,hcd->hd", data["hairfield:rootBarycentric"], pose[data["hairfield:rootTriangle"]])
        points = np.asarray(hair.GetPointsAttr().Get(frame))
        assert np.abs(points[data["starts"]] - roots).max() < 1e-4, frame
    assert np.asarray(skin.GetPointsAttr().Get(3))[:, 1].max() > 4.0  # the elbow did bend


def test_a_shot_folder_can_be_moved_every_layer_holds_relative_paths_and_nothing_run_specific(tmp_path):
    import socket

    before = tmp_path / "before"
    before.mkdir()
    result = usd_hairfield.process(wobbling_ball(before / "ball.usda", 3, count=400))
    expected = read_curves(result.groomed_layer, "/Ball_hair/curves", Usd.TimeCode(3))["points"]
    after = tmp_path / "elsewhere" / "after"
    after.parent.mkdir()
    before.rename(after)
    written = [p for p in sorted(after.rglob("*")) if p.is_file() and p.name != "ball.usda"]
    for layer in written:
        text = Sdf.Layer.FindOrOpen(str(layer)).ExportToString()
        assert str(tmp_path) not in text and socket.gethostname() not in text, layer.name
    moved = read_curves(after / "ball.groomed.usda", "/Ball_hair/curves", Usd.TimeCode(3))["points"]
    assert np.array_equal(moved, expected)


def test_subframe_samples_become_explicit_clips_and_usd_interpolates_between_frames(tmp_path):
    source = wobbling_ball(tmp_path / "ball.usda", 3, count=400)
    stage = Usd.Stage.Open(str(source))
    skin = UsdGeom.Mesh(stage.GetPrimAtPath("/Ball")).GetPointsAttr()
    skin.Set((np.asarray(skin.Get(1)) * 1.2).astype(np.float32), 1.5)  # a subframe pose, far from its neighbours
    stage.GetRootLayer().Save()
    result = usd_hairfield.process(source)
    clips = sorted(p.name for p in (tmp_path / "ball.hair.clips").glob("*.usdc"))
    assert clips == ["ball.hair.0001.usdc", "ball.hair.0002.usdc", "ball.hair.0003.usdc", "ball.hair.1.500.usdc"]
    groomed = Usd.Stage.Open(str(result.groomed_layer))
    data = read_curves(result.groomed_layer, "/Ball_hair/curves", Usd.TimeCode(1.5))
    pose = np.asarray(UsdGeom.Mesh(groomed.GetPrimAtPath("/Ball")).GetPointsAttr().Get(1.5), dtype=np.float64)
    roots = np.einsum("hc,hcd->hd", data["hairfield:rootBarycentric"], pose[data["hairfield:rootTriangle"]])
    assert np.abs(data["points"][data["starts"]] - roots).max() < 1e-5
    # between two frames the hair moves as the skin does: linearly, as USD interpolates both
    hair = UsdGeom.BasisCurves(groomed.GetPrimAtPath("/Ball_hair/curves")).GetPointsAttr()
    between = np.asarray(hair.Get(2.5), dtype=np.float64)
    assert np.allclose(between, 0.5 * (np.asarray(hair.Get(2), dtype=np.float64) + hair.Get(3)), atol=1e-6)
