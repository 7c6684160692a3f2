"""Peak memory of a 2-million-hair coat with its viewport proxy against the same coat without one.

Run from the repository root: ``python benchmarks/bench_proxy.py`` processes a copy of
``examples/paper/kappa3_mouse.usda`` with ``hairfield:count = 2,000,000`` (two chunks,
``curves_0000`` and ``curves_0001``) twice, each in a fresh process: with the default
``hairfield:proxyHairs`` (50,000) and with ``hairfield:proxyHairs = 0`` (no proxy). It prints one
JSON line per run (peak resident memory in MiB, wall seconds, hairs, proxy hairs) and the difference.

The proxy is chosen from the coat's plan and grown once by itself, so it costs what 50,000 hairs
cost, not a second coat: ``--one --proxy-hairs N`` runs a single case in this process.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

HAIRS = 2_000_000


def run_one(hairs: int, proxy_hairs: int) -> dict:
    from pxr import Usd

    import usd_hairfield
    from usd_hairfield import authoring

    with tempfile.TemporaryDirectory() as work:
        shot = Path(work) / "kappa3_mouse.usda"
        stage = Usd.Stage.Open(str(ROOT / "examples" / "paper" / "kappa3_mouse.usda"))
        authoring.apply_hair_field(stage.GetPrimAtPath("/Mouse/Body"), count=hairs, proxy_hairs=proxy_hairs)
        stage.GetRootLayer().Export(str(shot))
        begin = time.perf_counter()
        result = usd_hairfield.process(shot, Path(work) / "kappa3_mouse.hair.usdc")
        seconds = time.perf_counter() - begin
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # KiB on Linux
    return {"hairs": result.hairs, "proxy_hairs": min(proxy_hairs, hairs), "peak_mib": round(peak, 1),
            "seconds": round(seconds, 2)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hairs", type=int, default=HAIRS)
    parser.add_argument("--proxy-hairs", type=int, default=50_000)
    parser.add_argument("--one", action="store_true", help="run one case in this process")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(args.hairs, args.proxy_hairs)))
        return 0
    runs = []
    for proxy_hairs in (args.proxy_hairs, 0):
        out = subprocess.run([sys.executable, __file__, "--one", "--hairs", str(args.hairs),
                              "--proxy-hairs", str(proxy_hairs)], check=True, capture_output=True, text=True)
        runs.append(json.loads(out.stdout.splitlines()[-1]))
        print(out.stdout.strip())
    print(json.dumps({"proxy_costs_mib": round(runs[0]["peak_mib"] - runs[1]["peak_mib"], 1),
                      "proxy_costs_seconds": round(runs[0]["seconds"] - runs[1]["seconds"], 2)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
