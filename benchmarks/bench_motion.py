"""Characters in motion at the mouse's scale (SPEC §10): not a timed test, a measurement.

Run from the repository root: ``python benchmarks/bench_motion.py [FRAMES] [--only CASE …]``
(default 240 frames, every case; ``--only cache`` with a few frames measures posing alone). In a
temporary folder it builds, from ``examples/paper/kappa3_mouse.usda`` (224,339 hairs):

* the static mouse;
* the mouse rigged (a SkelRoot, two joints along the body, the head turning ±30° over FRAMES
  frames, vertex influences blended over the middle of the body);
* the mouse as a point cache of FRAMES frames (its points wobbling);

and prints one JSON line per case, each run in its own process: wall time and peak memory of the
static and the rig case, frames per second of the point-cache case with one range and with two
ranges side by side (``--frames``), and the hair layer's size against the frame count.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt  # noqa: E402

MOUSE = ROOT / "examples" / "paper" / "kappa3_mouse.usda"
CASES = ("static", "rig", "cache", "ranges", "sizes")
RUN = ("import json, resource, sys, time; t = time.perf_counter(); import usd_hairfield; "
       "usd_hairfield.process(sys.argv[1], **json.loads(sys.argv[2])); "
       "print(json.dumps({'seconds': time.perf_counter() - t, "
       "'peak_mib': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))")


def copy_mouse(path: Path, frames: int) -> Usd.Stage:
    layer = Sdf.Layer.FindOrOpen(str(MOUSE))
    copy = Sdf.Layer.CreateNew(str(path))
    copy.TransferContent(layer)
    stage = Usd.Stage.Open(copy)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(frames)
    return stage


def rigged_mouse(path: Path, frames: int) -> Path:
    stage = copy_mouse(path, frames)
    stage.GetPrimAtPath("/Mouse").SetTypeName("SkelRoot")
    skeleton = UsdSkel.Skeleton.Define(stage, "/Mouse/Skel")
    joints = ["hips", "hips/head"]
    skeleton.CreateJointsAttr(joints)
    neck = Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(2.0, 0, 0))
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0), neck]))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0), neck]))
    anim = UsdSkel.Animation.Define(stage, "/Mouse/Skel/Anim")
    anim.CreateJointsAttr(joints)
    anim.CreateTranslationsAttr(Vt.Vec3fArray([Gf.Vec3f(0), Gf.Vec3f(2.0, 0, 0)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1), Gf.Vec3h(1)]))
    rotations = anim.CreateRotationsAttr()
    for frame in range(1, frames + 1):
        turn = Gf.Rotation(Gf.Vec3d(0, 1, 0), 30.0 * np.sin(2 * np.pi * frame / frames)).GetQuat()
        rotations.Set(Vt.QuatfArray([Gf.Quatf(1), Gf.Quatf(turn)]), frame)
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    body = stage.GetPrimAtPath("/Mouse/Body")
    points = np.asarray(UsdGeom.Mesh(body).GetPointsAttr().Get(), dtype=np.float64)
    head = np.clip((points[:, 0] - 1.0) / 2.0, 0.0, 1.0)
    binding = UsdSkel.BindingAPI.Apply(body)
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 2).Set(Vt.IntArray.FromNumpy(np.tile(np.int32([0, 1]), len(points))))
    binding.CreateJointWeightsPrimvar(False, 2).Set(
        Vt.FloatArray.FromNumpy(np.stack([1 - head, head], 1).ravel().astype(np.float32)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    stage.GetRootLayer().Save()
    return path


def point_cache_mouse(path: Path, frames: int) -> Path:
    stage = copy_mouse(path, frames)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Mouse/Body"))
    points = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64)
    attr = mesh.GetPointsAttr()
    for frame in range(1, frames + 1):
        phase = 2 * np.pi * frame / 24
        pose = points.copy()
        pose[:, 1] += 0.2 * np.sin(phase + points[:, 0])
        attr.Set(Vt.Vec3fArray.FromNumpy(pose.astype(np.float32)), frame)
    stage.GetRootLayer().Save()
    return path


def run(source: Path, **options) -> dict:
    out = subprocess.run([sys.executable, "-c", RUN, str(source), json.dumps(options)], check=True,
                         capture_output=True, text=True, cwd=ROOT, env={"PYTHONPATH": str(ROOT)})
    return json.loads(out.stdout.strip().splitlines()[-1])


def ranges_side_by_side(source: Path, frames: int) -> float:
    half = frames // 2
    begin = time.perf_counter()
    runs = [subprocess.Popen([sys.executable, "-c", RUN, str(source), json.dumps({"frames": f})], cwd=ROOT,
                             env={"PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL)
            for f in (f"1:{half}", f"{half + 1}:{frames}")]
    assert all(r.wait() == 0 for r in runs)
    return time.perf_counter() - begin


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("frames", type=int, nargs="?", default=240, help="frames of the rig and the cache")
    parser.add_argument("--only", nargs="+", choices=CASES, default=CASES,
                        help="cases to run: static, rig, cache (one range), ranges (two side by side), "
                             "sizes (the hair layer against the frame count)")
    args = parser.parse_args()
    frames, cases = args.frames, set(args.only)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        if "static" in cases:
            static = folder / "static" / "mouse.usda"
            static.parent.mkdir()
            copy_mouse(static, frames).GetRootLayer().Save()
            print(json.dumps({"case": "static", **run(static)}))
        if "rig" in cases:
            rig = folder / "rig" / "mouse.usda"
            rig.parent.mkdir()
            print(json.dumps({"case": f"rig, {frames} frames", **run(rigged_mouse(rig, frames))}))
        cache = folder / "cache" / "mouse.usda"
        if cases & {"cache", "ranges"}:
            cache.parent.mkdir()
            point_cache_mouse(cache, frames)
        if "cache" in cases:
            one = run(cache)
            print(json.dumps({"case": f"point cache, {frames} frames, one range", **one,
                              "frames_per_second": frames / one["seconds"]}))
            clip_bytes = sum(p.stat().st_size for p in (cache.parent / "mouse.hair.clips").glob("*.usdc"))
            print(json.dumps({"case": "clip files", "frames": frames, "mib": clip_bytes / 2**20}))
        if "ranges" in cases:
            two = ranges_side_by_side(cache, frames)
            print(json.dumps({"case": f"point cache, {frames} frames, two ranges side by side",
                              "seconds": two, "frames_per_second": frames / two}))
        for count in (10, 40, frames) if "sizes" in cases else ():
            sized = folder / f"size{count}" / "mouse.usda"
            sized.parent.mkdir(exist_ok=True)
            point_cache_mouse(sized, count)
            run(sized, frames="1:1")  # the hair layer is the same whatever frames are computed
            print(json.dumps({"case": "hair layer size", "frames": count,
                              "bytes": (sized.parent / "mouse.hair.usdc").stat().st_size}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
