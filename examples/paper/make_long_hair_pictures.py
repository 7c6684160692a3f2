"""The long-haired mouse (issue 13): straight hairs against streamlines, and gravity.

    python examples/paper/make_long_hair_pictures.py [--work DIR] [--baseline CHECKOUT]

Grows the mouse with ``hairfield:lengthScale`` = 5 and previews it with ``usdhair preview`` (the
same view for every picture): ``docs/images/long_hair_streamlines.png`` with this checkout's
streamlines, ``docs/images/long_hair_gravity.png`` with ``hairfield:gravity`` = 1 besides, and —
given ``--baseline``, a checkout from before long hair (its hairs straight in their root's frame) —
``docs/images/long_hair_straight.png`` grown by that checkout's code.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

if __name__ == "__main__" and __package__ is None:  # run as a script from a checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pxr import Usd  # noqa: E402

from usd_hairfield import authoring  # noqa: E402

HERE = Path(__file__).resolve().parent
CHECKOUT = HERE.parents[1]
IMAGES = CHECKOUT / "docs" / "images"
#: A three-quarter view from the side and a little above: the ears, back and flank.
VIEW = ("--azimuth", "60", "--elevation", "20", "--size", "900x600")
#: A count that shows single hairs at this size and renders in seconds.
HAIRS = 40000


def usdhair(code: Path, *args: str) -> None:
    """Run ``usdhair`` from the checkout ``code`` (its package first on the path)."""
    env = dict(os.environ, PYTHONPATH=str(code))
    subprocess.run([sys.executable, "-m", "usd_hairfield.cli", *args], check=True, env=env)


def long_mouse(work: Path, name: str, **settings: float) -> Path:
    """A copy of the mouse with lengthScale 5, fewer hairs and ``settings`` (``apply_hair_field``'s)."""
    stage = Usd.Stage.Open(str(HERE / "kappa3_mouse.usda"))
    authoring.apply_hair_field(stage.GetPrimAtPath("/Mouse/Body"), length_scale=5.0, count=HAIRS, **settings)
    path = work / f"{name}.usda"
    stage.GetRootLayer().Export(str(path))
    return path


def picture(code: Path, source: Path, name: str) -> None:
    out = source.with_name(f"{name}.hair.usdc")
    usdhair(code, "process", str(source), "-o", str(out), "-q")
    usdhair(code, "preview", str(source.with_name(f"{name}.groomed.usda")), "-o", str(IMAGES / f"{name}.png"),
            *VIEW, "-q")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", type=Path, help="folder for the grown files (default: a temporary one)")
    parser.add_argument("--baseline", type=Path, help="a checkout whose straight hairs make the 'before' picture")
    args = parser.parse_args()
    IMAGES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        work = args.work or Path(scratch)
        work.mkdir(parents=True, exist_ok=True)
        picture(CHECKOUT, long_mouse(work, "long_hair_streamlines"), "long_hair_streamlines")
        picture(CHECKOUT, long_mouse(work, "long_hair_gravity", gravity=1.0),
                "long_hair_gravity")
        if args.baseline is not None:
            picture(args.baseline, long_mouse(work, "long_hair_straight"), "long_hair_straight")
    return 0


if __name__ == "__main__":
    sys.exit(main())
