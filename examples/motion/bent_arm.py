"""The README's "Characters in motion" picture: the bent arm's hair at its last frame, skinned by USD.

Builds the tests' two-joint arm rig (``tests/skel_rig.py``) with 20,000 hairs, grooms it, bakes
USD's own skinning (``UsdSkel.BakeSkinning``) into ``arm.baked.usda`` over the groomed layer and
renders its last frame with ``usdhair preview``::

    python examples/motion/bent_arm.py [WORK_FOLDER]      (default: a new temporary folder)
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from pxr import Gf, Sdf, Usd, UsdSkel  # noqa: E402

import usd_hairfield  # noqa: E402
from skel_rig import arm_rig  # noqa: E402

FRAMES = 4


def main() -> int:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="bent_arm."))
    folder.mkdir(parents=True, exist_ok=True)
    result = usd_hairfield.process(arm_rig(folder / "arm.usda", count=20000, frames=FRAMES))
    baked = Sdf.Layer.CreateNew(str(folder / "arm.baked.usda"))
    baked.subLayerPaths.append(f"./{result.groomed_layer.name}")
    stage = Usd.Stage.Open(baked)
    stage.SetEditTarget(Usd.EditTarget(baked))
    UsdSkel.BakeSkinning(stage.Traverse(), Gf.Interval(1, FRAMES))
    baked.Save()
    picture = ROOT / "docs" / "images" / "bent_arm.png"
    return subprocess.call([sys.executable, "-m", "usd_hairfield.cli", "preview", baked.realPath, "-o",
                            str(picture), "--frame", str(FRAMES), "--color-by", "direction"])


if __name__ == "__main__":
    sys.exit(main())
