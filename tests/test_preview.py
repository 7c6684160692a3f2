"""The software preview: pictures read back through OpenImageIO and checked for what they must show."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from meshes import icosphere_arrays
from usd_hairfield.errors import InputError, OutputError
from usd_hairfield.tools.preview import render_preview
from pxr import Gf, Usd, UsdGeom, Vt

WIDTH, HEIGHT = 200, 150
GREY = (0.5, 0.5, 0.5)
RED, GREEN, BLUE = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _read(path) -> np.ndarray:
    image = oiio.ImageInput.open(str(path))
    assert image is not None, oiio.geterror()
    spec = image.spec()
    pixels = image.read_image(oiio.UINT8)
    image.close()
    assert (spec.width, spec.height, spec.nchannels) == (WIDTH, HEIGHT, 3)
    return np.asarray(pixels, dtype=np.int64)


def _sphere(stage, path="/World/Ball"):
    points, triangles = icosphere_arrays(level=3, radius=1.0)
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(triangles), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(triangles.ravel().astype(np.int32)))
    mesh.CreateDisplayColorAttr([GREY])
    return mesh


def _curves(stage, path, roots, directions, colors, purpose=None):
    """Straight 4-point curves from each root along its direction (length 0.8), one colour each."""
    roots, directions = np.asarray(roots, float), np.asarray(directions, float)
    points = roots[:, None] + 0.8 * np.linspace(0, 1, 4)[None, :, None] * directions[:, None]
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.reshape(-1, 3).astype(np.float32)))
    curves.CreateCurveVertexCountsAttr([4] * len(roots))
    curves.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform).Set(colors)
    if purpose:
        curves.CreatePurposeAttr(purpose)
    return curves


def _stage(tmp_path, up_axis="Y", name="hairy.usda"):
    """A unit sphere with a red hair on top, a green one at +X, a blue one in front of it, a yellow
    guide and a magenta hair on the far side (hidden behind the sphere)."""
    stage = Usd.Stage.CreateNew(str(tmp_path / name))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    _sphere(stage)
    up = [0, 1, 0] if up_axis == "Y" else [0, 0, 1]
    front = [0, 0, 1] if up_axis == "Y" else [0, -1, 0]
    _curves(stage, "/World/Hair", [up, [1, 0, 0], front], [up, [1, 0, 0], front], [RED, GREEN, BLUE])
    _curves(stage, "/World/Guides", [[1, 0, 0]], [up], [(1.0, 1.0, 0.0)], purpose=UsdGeom.Tokens.guide)
    back = -np.array([0.6, 0.4, 0.7]) if up_axis == "Y" else -np.array([0.6, -0.7, 0.4])
    _curves(stage, "/World/Behind", [back / np.linalg.norm(back)], [back * 0.5], [(1.0, 0.0, 1.0)])
    stage.Save()
    return tmp_path / name


def _pure(pixels, channels):
    """Pixels bright in the given channels and dark in the others (a hair of that colour)."""
    on = np.zeros(3, bool)
    on[list(channels)] = True
    return (pixels[..., on] > 100).all(axis=-1) & (pixels[..., ~on] < 12).all(axis=-1)


def _grey(pixels):
    return (np.ptp(pixels, axis=-1) <= 2) & (pixels.max(axis=-1) > 60)


def test_sphere_alone_is_a_shaded_disc_framed_in_the_middle(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "ball.usda"))
    _sphere(stage)
    stage.Save()
    out = render_preview(tmp_path / "ball.usda", tmp_path / "ball.png", width=WIDTH, height=HEIGHT)
    assert out == tmp_path / "ball.png"
    pixels = _read(out)
    covered = _grey(pixels)
    # The framing spans 90 % of the smaller side: a disc of diameter 0.9·150 px.
    assert covered.mean() == pytest.approx(np.pi * (0.45 * HEIGHT) ** 2 / (WIDTH * HEIGHT), rel=0.1)
    rows, cols = np.nonzero(covered)
    assert rows.mean() == pytest.approx(HEIGHT / 2, abs=2) and cols.mean() == pytest.approx(WIDTH / 2, abs=2)
    # Headlight Lambert: the middle faces the camera (full grey 0.5 → sRGB 188), the rim is dark.
    assert pixels[HEIGHT // 2, WIDTH // 2] == pytest.approx([188] * 3, abs=4)
    assert pixels[covered].max() <= 192
    assert pixels[covered].min() < 120
    assert not covered[0, 0] and not covered[-1, -1]


def test_hairs_carry_their_display_color_and_are_depth_tested(tmp_path):
    pixels = _read(render_preview(_stage(tmp_path), tmp_path / "type.png", width=WIDTH, height=HEIGHT))
    for channel in range(3):  # the red, green and blue hairs each draw a line of pixels
        assert _pure(pixels, [channel]).sum() >= 15
    assert not _pure(pixels, [0, 1]).any()  # the yellow guide is not drawn
    assert not _pure(pixels, [0, 2]).any()  # the magenta hair behind the sphere is hidden
    assert _grey(pixels).sum() > 5000  # and the sphere is drawn under the hairs


@pytest.mark.parametrize("up_axis", ["Y", "Z"])
def test_the_up_axis_points_up_in_the_picture(tmp_path, up_axis):
    pixels = _read(render_preview(_stage(tmp_path, up_axis), tmp_path / "up.png", width=WIDTH, height=HEIGHT))
    sphere_rows = np.nonzero(_grey(pixels))[0]
    hair_rows = np.nonzero(_pure(pixels, [0]))[0]  # the red hair stands on the up pole
    assert hair_rows.max() < np.percentile(sphere_rows, 25)


def test_color_by_direction_maps_root_to_tip_onto_rgb(tmp_path):
    pixels = _read(render_preview(_stage(tmp_path), tmp_path / "dir.png", color_by="direction",
                                  width=WIDTH, height=HEIGHT))
    assert not _pure(pixels, [0]).any()  # no displayColor red any more
    r, g, b = (pixels[..., k] for k in range(3))
    # +Y → (0.5, 1, 0.5), +X → (1, 0.5, 0.5), +Z → (0.5, 0.5, 1), shaded by the same factor.
    for big, (small_a, small_b) in ((g, (r, b)), (r, (g, b)), (b, (r, g))):
        hair = (big > 1.2 * small_a + 10) & (np.abs(small_a - small_b) <= 3)
        assert hair.sum() >= 15


def test_world_transforms_are_applied(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "moved.usda"))
    _sphere(stage)
    UsdGeom.Xform.Define(stage, "/Far").AddTranslateOp().Set(Gf.Vec3d(0, 5, 0))
    _curves(stage, "/Far/Hair", [[0, 0, 0]], [[1, 0, 0]], [RED])
    stage.Save()
    pixels = _read(render_preview(tmp_path / "moved.usda", tmp_path / "moved.png", width=WIDTH, height=HEIGHT))
    # The hair, five units above the sphere, is drawn entirely above it.
    assert np.nonzero(_pure(pixels, [0]))[0].max() < np.nonzero(_grey(pixels))[0].min()


def test_frame_picks_the_time_code_and_defaults_to_the_start(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "anim.usda"))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(10)
    _sphere(stage)
    translate = UsdGeom.Xform.Define(stage, "/Mover").AddTranslateOp()
    translate.Set(Gf.Vec3d(0, 0, 0), 1)
    translate.Set(Gf.Vec3d(0, -2.4, 0), 10)
    _curves(stage, "/Mover/Hair", [[0, 1.1, 0]], [[1, 0, 0]], [RED])
    stage.Save()
    rows = {}
    for frame in (None, 1, 10):
        pixels = _read(render_preview(tmp_path / "anim.usda", tmp_path / f"anim_{frame}.png", frame=frame,
                                      width=WIDTH, height=HEIGHT))
        sphere = np.nonzero(_grey(pixels))[0]
        rows[frame] = np.nonzero(_pure(pixels, [0]))[0].mean() - (sphere.min() + sphere.max()) / 2
    assert rows[None] == rows[1] < -20  # above the sphere at the start
    assert rows[10] > 20  # below it at frame 10


def test_empty_stage_is_a_clear_error(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    UsdGeom.Xform.Define(stage, "/World")
    stage.Save()
    with pytest.raises(InputError, match="nothing to preview") as error:
        render_preview(tmp_path / "empty.usda", tmp_path / "empty.png")
    assert "empty.usda" in str(error.value)
    assert not (tmp_path / "empty.png").exists()


def test_bad_arguments_and_unwritable_outputs_raise(tmp_path):
    source = _stage(tmp_path)
    with pytest.raises(InputError, match="color_by"):
        render_preview(source, tmp_path / "x.png", color_by="rainbow")
    with pytest.raises(InputError, match="missing.usda: no such file"):
        render_preview(tmp_path / "missing.usda", tmp_path / "x.png")
    with pytest.raises(OutputError, match="x.nosuchformat"):
        render_preview(source, tmp_path / "x.nosuchformat", width=WIDTH, height=HEIGHT)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hairy.usda"]
