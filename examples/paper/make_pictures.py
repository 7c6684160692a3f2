"""Regenerate every picture of the README from real runs of the paper's four models.

    python examples/paper/make_pictures.py [--work DIR]

For each model it runs ``usd_hairfield.process`` (the mouse also with ``--method wind`` and with a
baked direction map), renders the coat and the field guides with ``usd_hairfield.tools.preview``, and
flattens the mouse's baked direction map into a picture of its direction pattern (and that of a
two-tile UDIM variant of the mouse, its UVs stretched over tiles 1001 and 1002). The pictures go to
``docs/images/``; the hair layers to ``--work`` (default ``build/pictures``, not committed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

if __name__ == "__main__" and __package__ is None:  # run as a script from a checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import OpenImageIO as oiio  # noqa: E402

import usd_hairfield  # noqa: E402
from usd_hairfield.tools.preview import render_preview  # noqa: E402

HERE = Path(__file__).resolve().parent
IMAGES = HERE.parents[1] / "docs" / "images"
MODELS = ("kappa0_plane", "kappa1_icosphere", "kappa2_sphere", "kappa3_mouse")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", type=Path, default=HERE.parents[1] / "build" / "pictures")
    args = parser.parse_args(argv)
    IMAGES.mkdir(parents=True, exist_ok=True)
    for model in MODELS:
        result = usd_hairfield.process(HERE / f"{model}.usda", args.work / f"{model}.hair.usdc",
                                       bake_maps=model == "kappa3_mouse")
        render_preview(result.groomed_layer, IMAGES / f"{model}_field.png", guides=True, width=480, height=360)
        render_preview(result.groomed_layer, IMAGES / f"{model}_coat.png", color_by="direction",
                       width=480, height=360)
    mouse = args.work / "kappa3_mouse.groomed.usda"
    render_preview(mouse, IMAGES / "mouse_types.png", width=640, height=480)
    wind = usd_hairfield.process(HERE / "kappa3_mouse.usda", args.work / "wind" / "kappa3_mouse.hair.usdc",
                                 method="wind", wind_direction=(0.0, 0.0, -1.0))
    render_preview(wind.groomed_layer, IMAGES / "mouse_wind.png", width=640, height=480)
    flatten_direction_map(args.work / "textures" / "Mouse_Body_direction.exr", IMAGES / "mouse_flat.png")
    udim = usd_hairfield.process(two_tile_mouse(args.work / "udim" / "kappa3_mouse.usda"), bake_maps=True)
    tiles = [udim.hair_layer.parent / "textures" / f"Mouse_Body_direction.{tile}.exr" for tile in (1001, 1002)]
    write_rgb(np.concatenate([flattened(tiles[0]), np.full((512, 4, 3), 1.0), flattened(tiles[1])], axis=1),
              IMAGES / "mouse_flat_udim.png")
    for picture in sorted(IMAGES.glob("*.png")):
        print(picture.relative_to(HERE.parents[1]))
    return 0


def two_tile_mouse(path: Path) -> Path:
    """A copy of the mouse whose UVs are stretched twice as wide: tiles 1001 and 1002 (UDIM)."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(HERE / "kappa3_mouse.usda"))
    primvar = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Mouse/Body")).GetPrimvar("st")
    primvar.Set((np.asarray(primvar.Get()) * [2.0, 1.0]).astype(np.float32))
    path.parent.mkdir(parents=True, exist_ok=True)
    stage.GetRootLayer().Export(str(path))
    return path


def flatten_direction_map(map_path: Path, output: Path, *, size: int = 512, spacing: int = 16) -> None:
    """The flattened coat of :func:`flattened` written to ``output``."""
    write_rgb(flattened(map_path, size=size, spacing=spacing), output)


def flattened(map_path: Path, *, size: int = 512, spacing: int = 16) -> np.ndarray:
    """(size, size, 3) the flattened coat: hue = direction angle on (T, B), a short stroke per
    ``spacing`` texels."""
    image = oiio.ImageBuf(str(map_path))
    if image.has_error:
        raise RuntimeError(f"{map_path}: {image.geterror()}")
    resized = oiio.ImageBufAlgo.resize(image, roi=oiio.ROI(0, size, 0, size, 0, 1, 0, 4))
    pixels = resized.get_pixels(oiio.FLOAT)
    r, g, alpha = pixels[..., 0], pixels[..., 1], pixels[..., 3]
    hue = (np.arctan2(g, r) / (2 * np.pi)) % 1.0
    rgb = _hsv_to_rgb(hue, 0.55, 0.95) * alpha[..., None] + 0.2 * (1 - alpha[..., None])
    # strokes: along (R, G) with +G pointing up the image (st's v grows upwards)
    ys, xs = np.mgrid[spacing // 2:size:spacing, spacing // 2:size:spacing]
    keep = alpha[ys, xs] > 0.5
    ys, xs = ys[keep], xs[keep]
    direction = np.stack([r[ys, xs], -g[ys, xs]], axis=1)
    direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-6)
    t = np.linspace(-0.45, 0.45, 2 * spacing)
    px = np.rint(xs[:, None] + t * spacing * direction[:, :1]).astype(int).clip(0, size - 1)
    py = np.rint(ys[:, None] + t * spacing * direction[:, 1:]).astype(int).clip(0, size - 1)
    rgb[py, px] = 0.1
    head = np.rint([xs + 0.45 * spacing * direction[:, 0], ys + 0.45 * spacing * direction[:, 1]]).astype(int)
    rgb[head[1].clip(0, size - 1), head[0].clip(0, size - 1)] = 1.0
    return rgb


def write_rgb(rgb: np.ndarray, output: Path) -> None:
    height, width = rgb.shape[:2]
    out = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, "uint8"))
    out.set_pixels(oiio.ROI(0, width, 0, height, 0, 1, 0, 3), np.clip(rgb, 0, 1).astype(np.float32))
    if not out.write(str(output)):
        raise RuntimeError(f"{output}: {out.geterror()}")


def _hsv_to_rgb(h, s, v):
    i = np.floor(h * 6).astype(int) % 6
    f = h * 6 - np.floor(h * 6)
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    table = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)]
    channels = [np.choose(i, [row[c] * np.ones_like(h) for row in table]) for c in range(3)]
    return np.stack(channels, axis=-1)


if __name__ == "__main__":
    sys.exit(main())
