"""Speed and scale of usd_hairfield, measured as whole processes (issue #6).

Run from the repository root with the project's interpreter::

    python benchmarks/run.py [--quick] [--only NAME ...] [--blender-python PATH] [--record]

Benchmarks (``--only``): ``help``, ``table2`` (the paper's four examples, whole process and per
stage), ``floor`` and ``blender`` (the mouse coat beside the floor and Blender's particle hair and
Curves hair, interleaved),
``hairs`` (10k → 10M hairs on the mouse mesh), ``mesh`` (1k → 1.3M-face icospheres, 100k hairs),
``mesh-all`` (the two largest with vertex, face and edge constraints),
``jobs`` (``--jobs 1`` against ``--jobs 2``), ``scale`` (10M hairs on the mouse beside the floor
writing the same arrays in the same chunks, interleaved, with the pipeline's stages). Wall times are medians of repeated child processes;
peak RSS is the child's own ``ru_maxrss`` from ``os.wait4``. ``--record`` appends the Markdown
report to ``benchmarks/RESULTS.md``. The scratch files go to a temporary folder. The package is
byte-compiled first, as ``pip install`` does, so children never pay for compiling it.
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = Path(__file__).resolve().parent
MOUSE = ROOT / "examples" / "paper" / "kappa3_mouse.usda"
#: The paper's Table 2 (seconds), by example file stem.
PAPER_SECONDS = {"kappa0_plane": 2.0, "kappa1_icosphere": 24.25, "kappa2_sphere": 47.97,
                 "kappa3_mouse": 431.5}
MOUSE_HAIRS = 224_339
HAIR_COUNTS = (10_000, 100_000, 1_000_000, 3_000_000, 10_000_000)
MESH_LEVELS = (3, 4, 5, 6, 7, 8)            # 1,280 … 1,310,720 faces
MESH_HAIRS = 100_000


def measured(command: list[str]) -> tuple[float, int, str]:
    """``(wall seconds, peak RSS bytes of this child alone, stdout)``; raises if the child fails."""
    begin = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        child = subprocess.Popen(command, stdout=out, stderr=err, text=True, env=_env())
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - begin
        child.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        if child.returncode:
            raise RuntimeError(f"{' '.join(command)} failed ({child.returncode}):\n{err.read()[-2000:]}")
        return wall, usage.ru_maxrss * 1024, out.read()


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def usdhair(*args) -> list[str]:
    return [sys.executable, "-m", "usd_hairfield.cli", *map(str, args)]


def median_of(command: list[str], repeat: int) -> tuple[float, int]:
    runs = [measured(command) for _ in range(repeat)]
    return statistics.median(r[0] for r in runs), max(r[1] for r in runs)


def interleaved(commands: dict, rounds: int) -> tuple[dict, dict]:
    """Every command once a round, in turn, for ``rounds`` rounds: ``(wall seconds by name, the
    largest peak RSS bytes by name)``."""
    times: dict = {name: [] for name in commands}
    peaks: dict = {name: 0 for name in commands}
    for _ in range(rounds):
        for name, command in commands.items():
            wall, peak, _ = measured(command)
            times[name].append(wall)
            peaks[name] = max(peaks[name], peak)
    return times, peaks


def with_count(source: Path, count: int, target: Path) -> Path:
    """A copy of an example asset with another ``hairfield:count``."""
    text = source.read_text()
    old = next(line for line in text.splitlines() if "int hairfield:count" in line)
    target.write_text(text.replace(old, old.split("=")[0] + f"= {count}"))
    return target


def coat_size(hair_layer: Path) -> tuple[int, int, int]:
    """``(hairs of the coats, curves written, points written)`` of a hair layer: the viewport proxies
    (purpose proxy) are written too but are not more hairs."""
    return coat_prims(hair_layer)[:3]


def coat_prims(hair_layer: Path) -> tuple[int, int, int, int]:
    """:func:`coat_size` and the most curves a prim holds (the layer's chunking). Read in a child
    so this process never imports pxr."""
    code = ("import sys; from pxr import Usd, UsdGeom\n"
            "s = Usd.Stage.Open(sys.argv[1]); h = c = p = m = 0\n"
            "for prim in s.TraverseAll():\n"
            "    curves = UsdGeom.BasisCurves(prim)\n"
            "    if curves and prim.GetName().startswith('curves'):\n"
            "        n = len(curves.GetCurveVertexCountsAttr().Get()); c += n; m = max(m, n)\n"
            "        h += 0 if curves.GetPurposeAttr().Get() == UsdGeom.Tokens.proxy else n\n"
            "        p += len(curves.GetPointsAttr().Get())\n"
            "print(h, c, p, m)")
    _, _, out = measured([sys.executable, "-c", code, str(hair_layer)])
    hairs, curves, points, most = out.split()
    return int(hairs), int(curves), int(points), int(most)


# ----------------------------------------------------------------------------------------------

def bench_help(report, args, work: Path) -> None:
    wall, peak = median_of(usdhair("--help"), 3 if args.quick else 7)
    report.line(f"`usdhair --help`: {wall:.3f} s, {peak / 2**20:.0f} MiB (median of whole processes)")


def bench_table2(report, args, work: Path) -> None:
    report.line("| example | hairs | whole process (s) | paper (s) | speed-up | "
                "import | read | field | plan | grow | write | save | bytes/hair |")
    report.line("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for stem, paper in PAPER_SECONDS.items():
        source = ROOT / "examples" / "paper" / f"{stem}.usda"
        out = work / f"{stem}.hair.usdc"
        wall, _ = median_of(usdhair("process", source, "-o", out), 1 if args.quick else 3)
        _, _, line = measured([sys.executable, str(BENCH / "stages.py"), str(source), str(out)])
        stages = json.loads(line)
        hairs, _, _ = coat_size(out)
        report.line(f"| {stem} | {hairs:,} | {wall:.2f} | {paper} | {paper / wall:.0f}× | "
                    + " | ".join(f"{stages[k]:.2f}" for k in
                                 ("import", "read", "field", "plan", "grow", "write", "save"))
                    + f" | {out.stat().st_size / max(hairs, 1):.0f} |")


def bench_mouse(report, args, work: Path) -> None:
    """The mouse coat beside the floor and (when bpy is there) Blender, interleaved."""
    repeat = 3 if args.quick else max(5, args.repeat)
    out = work / "mouse.hair.usdc"
    measured(usdhair("process", MOUSE, "-o", out))          # warm-up, and the coat's sizes
    hairs, curves, points = coat_size(out)
    commands = {"usdhair": usdhair("process", MOUSE, "-o", out),
                "floor": [sys.executable, str(BENCH / "floor.py"), str(curves), str(points),
                          str(work / "floor.usdc")]}
    if "blender" in args.only_set:
        # Blender 5.0's two hair systems: the legacy particles and the Curves object grown by the
        # bundled "Generate Hair Curves" node group (the one its users pick today).
        for name, script in (("blender particles", "blender_hair.py"), ("blender curves", "blender_curves.py")):
            commands[name] = [args.blender_python, str(BENCH / script), str(MOUSE), str(MOUSE_HAIRS),
                              str(work / f"{script}.usdc")]
    times, peaks = interleaved(commands, repeat)
    mine = statistics.median(times["usdhair"])
    report.line(f"Mouse coat ({hairs:,} hairs; with its viewport proxy {curves:,} curves and {points:,} "
                f"points written, which the floor writes too), {repeat} interleaved runs each, whole processes:")
    report.line("")
    report.line("| process | median (s) | runs (s) | peak RSS (MiB) | usdhair ÷ this |")
    report.line("|---|---:|---|---:|---:|")
    for name, runs in times.items():
        med = statistics.median(runs)
        report.line(f"| {name} | {med:.2f} | {', '.join(f'{r:.2f}' for r in runs)} | "
                    f"{peaks[name] / 2**20:.0f} | {mine / med:.2f} |")
    report.line("")
    for name, target in (("blender curves", "≥ 2"), ("blender particles", "≥ 4")):
        if name in times:
            report.line(f"{name} ÷ usdhair = {statistics.median(times[name]) / mine:.2f} (target {target})  ")
    report.line(f"usdhair ÷ floor = {mine / statistics.median(times['floor']):.2f} (target ≤ 1.5)")


def bench_hairs(report, args, work: Path) -> None:
    counts = HAIR_COUNTS[:3] if args.quick else HAIR_COUNTS
    report.line("| hairs | wall (s) | peak RSS (MiB) | µs/hair | hair layer bytes/hair |")
    report.line("|---:|---:|---:|---:|---:|")
    walls = {}
    for count in counts:
        source = with_count(MOUSE, count, work / f"hairs_{count}.usda")
        out = work / f"hairs_{count}.hair.usdc"
        wall, peak, _ = measured(usdhair("process", source, "-o", out))
        walls[count] = wall
        report.line(f"| {count:,} | {wall:.2f} | {peak / 2**20:.0f} | {wall / count * 1e6:.2f} | "
                    f"{out.stat().st_size / count:.0f} |")
        out.unlink()
    if 1_000_000 in walls and 10_000_000 in walls:
        report.line(f"\n10M ÷ 1M = {walls[10_000_000] / walls[1_000_000]:.1f} (target ≤ 12)")


def bench_mesh(report, args, work: Path) -> None:
    levels = MESH_LEVELS[:3] if args.quick else MESH_LEVELS
    report.line(f"Icospheres with {MESH_HAIRS:,} hairs (mouse preset, a source and a sink), "
                "including reading the mesh:")
    _mesh_table(report, work, levels, [])


def bench_mesh_all(report, args, work: Path) -> None:
    levels = MESH_LEVELS[2:3] if args.quick else MESH_LEVELS[-2:]
    report.line(f"Icospheres with {MESH_HAIRS:,} hairs and every kind of constraint (a source, a sink, "
                "a vortex and a line of edges around the equator: the edge-constraint solve), "
                "including reading the mesh:")
    _mesh_table(report, work, levels, ["--all-constraints"])


def _mesh_table(report, work: Path, levels, options: list[str]) -> None:
    report.line("")
    report.line("| faces | wall (s) | peak RSS (MiB) | import | read | field | plan | grow | write | save |")
    report.line("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for level in levels:
        source = work / f"icosphere_{level}.usdc"
        measured([sys.executable, str(BENCH / "make_icosphere.py"), str(level), str(MESH_HAIRS),
                  str(source), *options])
        out = work / f"icosphere_{level}.hair.usdc"
        wall, peak, _ = measured(usdhair("process", source, "-o", out))
        _, _, line = measured([sys.executable, str(BENCH / "stages.py"), str(source), str(out)])
        stages = json.loads(line)
        report.line(f"| {20 * 4 ** level:,} | {wall:.2f} | {peak / 2**20:.0f} | "
                    + " | ".join(f"{stages[k]:.2f}" for k in
                                 ("import", "read", "field", "plan", "grow", "write", "save")) + " |")


def bench_scale(report, args, work: Path) -> None:
    """10M hairs (1M with ``--quick``) beside the floor that writes the same chunks, interleaved."""
    count = 1_000_000 if args.quick else 10_000_000
    pairs = 1 if args.quick else max(2, args.repeat // 3)
    source = with_count(MOUSE, count, work / f"scale_{count}.usda")
    out = work / "scale.hair.usdc"
    _, _, line = measured([sys.executable, str(BENCH / "stages.py"), str(source), str(out)])
    stages = json.loads(line)
    hairs, curves, points, chunk = coat_prims(out)
    commands = {"usdhair": usdhair("process", source, "-o", out),
                "floor": [sys.executable, str(BENCH / "floor.py"), str(curves), str(points),
                          str(work / "floor.usdc"), str(chunk)]}
    times, peaks = interleaved(commands, pairs)
    report.line(f"{hairs:,} hairs on the mouse ({curves:,} curves with the proxy, {points:,} points, "
                f"prims of at most {chunk:,} curves), {pairs} interleaved pairs, whole processes:")
    report.line("")
    report.line("| process | median (s) | runs (s) | peak RSS (MiB) |")
    report.line("|---|---:|---|---:|")
    for name, runs in times.items():
        report.line(f"| {name} | {statistics.median(runs):.2f} | {', '.join(f'{r:.2f}' for r in runs)} | "
                    f"{peaks[name] / 2**20:.0f} |")
    ratio = [a / b for a, b in zip(times["usdhair"], times["floor"])]
    report.line("")
    report.line(f"usdhair ÷ floor = {statistics.median(ratio):.2f} wall (pair by pair; target ≤ 2), "
                f"peak {peaks['usdhair'] / max(peaks['floor'], 1):.2f} (target ≤ 1.25)  ")
    report.line("Stages of one more run (s): " + ", ".join(f"{k} {stages[k]:.1f}" for k in
                                                        ("import", "read", "field", "plan", "grow", "write",
                                                         "save", "total")) + "  ")
    report.line("CPU seconds of all threads (page faults): " + ", ".join(
        f"{k} {stages['cpu'][k]:.1f} ({stages['faults'][k]:,})" for k in ("plan", "grow", "write", "save")))


def bench_jobs(report, args, work: Path) -> None:
    report.line("| coat | --jobs 1 (s) | --jobs 2 (s) | ratio |")
    report.line("|---|---:|---:|---:|")
    for count in (MOUSE_HAIRS, 1_000_000 if args.quick else 3_000_000):
        source = with_count(MOUSE, count, work / f"jobs_{count}.usda")
        walls = {1: [], 2: []}
        for _ in range(1 if args.quick else 3):
            for jobs in (1, 2):
                walls[jobs].append(measured(usdhair("process", source, "-o", work / "jobs.hair.usdc",
                                                    "--jobs", jobs))[0])
        one, two = statistics.median(walls[1]), statistics.median(walls[2])
        report.line(f"| mouse, {count:,} hairs | {one:.2f} | {two:.2f} | {one / two:.2f} |")


BENCHMARKS = {"help": bench_help, "table2": bench_table2, "floor": bench_mouse, "blender": bench_mouse,
              "hairs": bench_hairs, "mesh": bench_mesh, "mesh-all": bench_mesh_all, "jobs": bench_jobs,
              "scale": bench_scale}


class Report:
    def __init__(self):
        self.lines: list[str] = []

    def line(self, text: str) -> None:
        print(text, flush=True)
        self.lines.append(text)


def machine() -> str:
    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() \
        else platform.processor()
    memory = next((line.split()[1] for line in Path("/proc/meminfo").read_text().splitlines()
                   if line.startswith("MemTotal")), "0") if Path("/proc/meminfo").exists() else "0"
    stamp = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    return (f"{stamp}; {os.cpu_count()} CPUs ({cpu}), {int(memory) / 2**20:.1f} GiB; Python "
            f"{platform.python_version()}; shared machine, other jobs running: numbers are noisy")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer repeats and smaller sizes")
    parser.add_argument("--only", nargs="+", choices=sorted(BENCHMARKS), metavar="NAME",
                        help=f"run only these: {', '.join(BENCHMARKS)}")
    parser.add_argument("--blender-python", metavar="PATH",
                        help="an interpreter with bpy (e.g. a venv with bpy==5.0.1) for the side-by-side")
    parser.add_argument("--repeat", type=int, default=5, help="interleaved runs of the mouse side-by-side")
    parser.add_argument("--record", action="store_true", help="append the report to benchmarks/RESULTS.md")
    args = parser.parse_args()
    args.only_set = set(args.only or BENCHMARKS)
    if args.blender_python is None:
        args.only_set.discard("blender")
    # Byte-compile the package as `pip install` does: a run from a source tree with
    # PYTHONDONTWRITEBYTECODE set would otherwise compile every module in every child (~70 ms).
    compileall.compile_dir(ROOT / "usd_hairfield", quiet=1)
    report = Report()
    report.line(f"## Run of {machine()}")
    report.line("")
    report.line(f"`{' '.join(['python', *sys.argv])}`")
    done = set()
    with tempfile.TemporaryDirectory(prefix="usdhair-bench-") as folder:
        for name, bench in BENCHMARKS.items():
            if name not in args.only_set or bench in done:
                continue
            done.add(bench)
            report.line(f"\n### {name}\n")
            bench(report, args, Path(folder))
    if args.record:
        with open(BENCH / "RESULTS.md", "a") as results:
            results.write("\n" + "\n".join(report.lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
