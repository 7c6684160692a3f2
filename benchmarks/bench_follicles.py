"""Whole-process time of the mouse with follicles against blue noise (SPEC §14: at most 3×).

Run from the repository root: ``python benchmarks/bench_follicles.py [--pattern follicles|blueNoise]``
processes a copy of ``examples/paper/kappa3_mouse.usda`` with that ``hairfield:rootPattern`` in a
temporary folder. Compare the two whole processes in turn (A B A B …, the ratio pair by pair), e.g.
with hyperfine::

    hyperfine -w 1 -r 9 'python benchmarks/bench_follicles.py --pattern blueNoise' \\
        'python benchmarks/bench_follicles.py --pattern follicles'
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pxr import Sdf, Usd  # noqa: E402

import usd_hairfield  # noqa: E402
from usd_hairfield.schema import tokens  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pattern", default="follicles", choices=("follicles", "blueNoise"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        shot = Path(work) / "kappa3_mouse.usda"
        stage = Usd.Stage.Open(str(ROOT / "examples" / "paper" / "kappa3_mouse.usda"))
        body = stage.GetPrimAtPath("/Mouse/Body")
        body.CreateAttribute(tokens.ROOT_PATTERN, Sdf.ValueTypeNames.Token, custom=False,
                             variability=Sdf.VariabilityUniform).Set(args.pattern)
        stage.GetRootLayer().Export(str(shot))
        usd_hairfield.process(shot, Path(work) / "kappa3_mouse.hair.usdc")
    return 0


if __name__ == "__main__":
    sys.exit(main())
