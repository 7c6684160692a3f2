"""The preview's camera (SPEC §12): --azimuth/--elevation, --camera PRIM, and --color-by with --guides."""

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from test_cli import files, one_line_error
from test_preview import HEIGHT, WIDTH, _grey, _pure, _read, _sphere, _stage
from usd_hairfield.cli import main
from usd_hairfield.errors import InputError
from usd_hairfield.tools.preview import render_preview


def test_azimuth_turns_the_view_around_the_up_axis(tmp_path):
    source = _stage(tmp_path)
    front = _read(render_preview(source, tmp_path / "front.png", width=WIDTH, height=HEIGHT))
    back = _read(render_preview(source, tmp_path / "back.png", width=WIDTH, height=HEIGHT, azimuth=220.0))
    magenta = [0, 2]
    assert not _pure(front, magenta).any() and _pure(back, magenta).sum() >= 5   # the far hair shows
    assert _pure(back, [2]).sum() < _pure(front, [2]).sum() / 2                  # the front one hides


def test_elevation_from_below_hides_the_hair_on_top(tmp_path):
    source = _stage(tmp_path)
    below = _read(render_preview(source, tmp_path / "below.png", width=WIDTH, height=HEIGHT, elevation=-90.0))
    assert not _pure(below, [0]).any()
    assert _grey(below).sum() > 2000


def test_a_usd_camera_is_looked_through(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "shot.usda"))
    _sphere(stage)
    camera = UsdGeom.Camera.Define(stage, "/Cam")
    camera.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 10.0))     # looking down -Z at the sphere
    camera.CreateFocalLengthAttr(50.0)
    camera.CreateHorizontalApertureAttr(20.955)
    stage.Save()
    pixels = _read(render_preview(tmp_path / "shot.usda", tmp_path / "cam.png", width=WIDTH, height=HEIGHT,
                                  camera="/Cam"))
    covered = _grey(pixels)
    focal = WIDTH * 50.0 / 20.955                               # pixels
    radius = focal * np.tan(np.arcsin(1.0 / 10.0))
    assert covered.sum() == pytest.approx(np.pi * radius ** 2, rel=0.1)
    rows, cols = np.nonzero(covered)
    assert rows.mean() == pytest.approx(HEIGHT / 2, abs=1.5) and cols.mean() == pytest.approx(WIDTH / 2, abs=1.5)


def test_color_by_works_with_guides(tmp_path):
    source = _stage(tmp_path)   # its guide runs from (1, 0, 0) towards +Y, yellow
    by_type = _read(render_preview(source, tmp_path / "t.png", width=WIDTH, height=HEIGHT, guides=True))
    by_direction = _read(render_preview(source, tmp_path / "d.png", width=WIDTH, height=HEIGHT, guides=True,
                                        color_by="direction"))
    assert _pure(by_type, [0, 1]).sum() >= 10 and not _pure(by_direction, [0, 1]).any()
    r, g, b = (by_direction[..., k] for k in range(3))
    assert ((g > 1.2 * r + 10) & (np.abs(r - b) <= 3)).sum() >= 10      # +Y → (0.5, 1, 0.5)


@pytest.mark.parametrize("camera, words", [("/Nowhere", "no camera at /Nowhere"),
                                           ("/World/Ball", "/World/Ball is a Mesh, not a Camera")])
def test_a_camera_that_is_not_one_is_one_error_line(tmp_path, capsys, camera, words):
    source = _stage(tmp_path)
    assert main(["preview", str(source), "-o", str(tmp_path / "p.png"), "--camera", camera]) == 2
    assert words in one_line_error(capsys.readouterr().err)
    assert files(tmp_path) == ["hairy.usda"]


def test_camera_and_angles_do_not_mix(tmp_path, capsys):
    source = _stage(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main(["preview", str(source), "-o", str(tmp_path / "p.png"), "--camera", "/Cam", "--azimuth", "10"])
    assert exit_info.value.code == 2
    assert "--camera" in capsys.readouterr().err
    assert files(tmp_path) == ["hairy.usda"]
    with pytest.raises(InputError, match="elevation"):
        render_preview(source, tmp_path / "p.png", elevation=120.0)
