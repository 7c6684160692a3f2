"""The flattened mouse (Fig. 6) with its roots: blue noise beside follicles, guard hairs highlighted.

    python examples/paper/make_follicle_picture.py [--work DIR]

Processes the mouse with ``hairfield:rootPattern`` = ``blueNoise`` and = ``follicles`` and draws
every root at its UV (the pelt unrolled as in ``make_pictures.py``): the top row the guard hairs
alone over the whole pelt, the bottom row a small window of the back with every hair (guard red
and large, awl orange, auchene green, zigzag blue). Writes ``docs/images/mouse_follicles.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

if __name__ == "__main__" and __package__ is None:  # run as a script from a checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import OpenImageIO as oiio  # noqa: E402
from pxr import Sdf, Usd, UsdGeom  # noqa: E402

import usd_hairfield  # noqa: E402
from usd_hairfield.groom.presets import MOUSE  # noqa: E402
from usd_hairfield.schema import tokens  # noqa: E402

HERE = Path(__file__).resolve().parent
OUTPUT = HERE.parents[1] / "docs" / "images" / "mouse_follicles.png"
PANEL = 512
#: The zoomed window, in UV units (centre and half-width).
WINDOW = ((0.5, 0.55), 0.03)


def roots_of(work: Path, pattern: str) -> tuple[np.ndarray, np.ndarray]:
    """(h, 2) root UVs and (h,) type names of the mouse grown with that root pattern."""
    stage = Usd.Stage.Open(str(HERE / "kappa3_mouse.usda"))
    stage.GetPrimAtPath("/Mouse/Body").CreateAttribute(
        tokens.ROOT_PATTERN, Sdf.ValueTypeNames.Token, custom=False,
        variability=Sdf.VariabilityUniform).Set(pattern)
    shot = work / pattern / "kappa3_mouse.usda"
    shot.parent.mkdir(parents=True, exist_ok=True)
    stage.GetRootLayer().Export(str(shot))
    usd_hairfield.process(shot, shot.with_suffix(".hair.usdc"))
    groomed = Usd.Stage.Open(str(shot.with_suffix(".groomed.usda")))
    curves = groomed.GetPrimAtPath("/Mouse/Body_hair/curves")
    primvars = UsdGeom.PrimvarsAPI(curves)
    st = np.asarray(primvars.GetPrimvar("st").ComputeFlattened(), dtype=np.float64)
    names = np.asarray(primvars.GetPrimvar(tokens.HAIR_TYPE.removeprefix("primvars:")).ComputeFlattened())
    return st, names


def draw(st: np.ndarray, names: np.ndarray, window=None, only=None) -> np.ndarray:
    """(PANEL, PANEL, 3) picture of the roots (dots), v up."""
    image = np.full((PANEL, PANEL, 3), 0.12, dtype=np.float32)
    (cu, cv), half = window if window else ((0.5, 0.5), 0.5)
    colours = {t.name: np.array(t.color, dtype=np.float32) for t in MOUSE}
    for name in (only or ("zigzag", "awl", "auchene", "guard")):
        mine = names == name
        x = ((st[mine, 0] - cu + half) / (2 * half) * PANEL).astype(int)
        y = ((cv + half - st[mine, 1]) / (2 * half) * PANEL).astype(int)
        radius = 1 if only else (3 if name == "guard" else 2)
        for dx in range(-radius + 1, radius):
            for dy in range(-radius + 1, radius):
                inside = (x + dx >= 0) & (x + dx < PANEL) & (y + dy >= 0) & (y + dy < PANEL)
                image[y[inside] + dy, x[inside] + dx] = colours[name]
    return image


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", type=Path, default=HERE.parents[1] / "build" / "pictures" / "follicles")
    args = parser.parse_args(argv)
    columns = []
    for pattern in ("blueNoise", "follicles"):
        st, names = roots_of(args.work, pattern)
        gap = np.ones((2 * PANEL + 8, 8, 3), dtype=np.float32)
        columns.append(np.concatenate([draw(st, names, only=("guard",)), np.ones((8, PANEL, 3), np.float32),
                                       draw(st, names, WINDOW)], axis=0))
        columns.append(gap)
    picture = np.concatenate(columns[:-1], axis=1)
    height, width = picture.shape[:2]
    out = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, "uint8"))
    out.set_pixels(oiio.ROI(0, width, 0, height, 0, 1, 0, 3), picture)
    if not out.write(str(OUTPUT)):
        raise RuntimeError(f"{OUTPUT}: {out.geterror()}")
    print(OUTPUT.relative_to(HERE.parents[1]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
