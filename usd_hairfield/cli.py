"""usdhair: grow hair on the USD meshes that carry HairFieldAPI, and inspect or validate the result.

  usdhair process shot.usda            writes shot.hair.usdc and shot.groomed.usda beside it
  usdhair validate asset.usda          the publish-hook check (exit 1 on errors)
  usdhair inspect shot.groomed.usda    hairs per mesh, type and region; densities; lengths
  usdhair preview shot.groomed.usda -o shot.png
  usdhair plugin-path                  the folder to put on PXR_PLUGINPATH_NAME

Exit codes: 0 success, 1 validation errors, 2 bad usage or unreadable/invalid input.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from usd_hairfield import __version__

EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2

#: The OpenBLAS kernel the command names before numpy loads, and what the processor needs for it.
BLAS_KERNEL, BLAS_KERNEL_NEEDS = "Haswell", frozenset({"avx2", "fma"})


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="usdhair", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logging")
    parser.add_argument("--version", action=_VersionAction, nargs=0,
                        help="show the version and what the output's bytes depend on, and exit")
    # Its own dest: a subcommand's --quiet default would overwrite the value given before it.
    parser.add_argument("--quiet", "-q", dest="quiet_before", action="store_true",
                        help="no progress or informational lines (also accepted after the command)")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    process = commands.add_parser("process", help="grow the hair of every groomed mesh in a file")
    process.add_argument("input", help="the shot or asset (.usd, .usda, .usdc)")
    process.add_argument("-o", "--output", metavar="HAIR_LAYER",
                         help="the hair layer to write (default: <input stem>.hair.usdc beside the input); "
                              "the groomed layer is written beside it")
    process.add_argument("--bake-maps", action="store_true", help="bake direction maps (needs primvars:st)")
    process.add_argument("--map-format", choices=("exr", "png", "tif"), default="exr")
    process.add_argument("--make-tx", action="store_true",
                         help="also write mip-mapped .tx textures of the maps (OpenImageIO make_texture)")
    process.add_argument("--method", choices=("field", "wind"), default="field",
                         help="field: the paper's method; wind: its control experiment")
    process.add_argument("--wind", metavar="X,Y,Z", type=_vector,
                         help="world-space wind direction for --method wind (default: down)")
    process.add_argument("--rest-frame", type=float, metavar="TIME",
                         help="time code of the rest pose of deforming meshes (default: first sample)")
    process.add_argument("--count", type=int, metavar="N",
                         help="hairs per mesh, overriding hairfield:count (0 = density x area)")
    process.add_argument("--max-hairs", type=int, metavar="N",
                         help="cap each mesh's coat at N hairs (the density is scaled down, with a warning)")
    process.add_argument("--jobs", "-j", type=int, default=1, metavar="N",
                         help="worker processes (default 1; 0 = one per core, at most 4); "
                              "the output does not depend on it")
    process.add_argument("--frames", metavar="A:B",
                         help="write only the value clips of frames A..B (inclusive) of moving hair; "
                              "ranges run in any order and together equal one full run")
    process.add_argument("--bake-skinning", action="store_true",
                         help="write the hair of UsdSkel rigs as value clips, without a skel binding")
    process.add_argument("--scheduler", metavar="ADDRESS",
                         help="run the work as tasks on this Dask distributed scheduler "
                              "(pip install 'usd_hairfield[distributed]')")
    process.add_argument("--quiet", "-q", action="store_true", help="no progress or informational lines")

    validate = commands.add_parser("validate", help="check a file for problems (exit 1 on errors)")
    validate.add_argument("input")
    validate.add_argument("--quiet", "-q", action="store_true")

    inspect = commands.add_parser("inspect", help="report what a groomed file holds")
    inspect.add_argument("input")
    inspect.add_argument("--json", action="store_true", help="machine-readable report")
    inspect.add_argument("--quiet", "-q", action="store_true")

    preview = commands.add_parser("preview", help="software render of the hair to a picture")
    preview.add_argument("input")
    preview.add_argument("-o", "--output", required=True, metavar="PICTURE", help="e.g. preview.png")
    preview.add_argument("--color-by", choices=("type", "direction"), default="type")
    preview.add_argument("--size", type=_size, default=(800, 600), metavar="WxH")
    preview.add_argument("--frame", type=float, metavar="TIME")
    preview.add_argument("--guides", action="store_true",
                         help="draw the field's guide arrows instead of the hair (--color-by applies)")
    preview.add_argument("--azimuth", type=float, metavar="DEG",
                         help="view from this many degrees about the up axis (0 = front; default 40)")
    preview.add_argument("--elevation", type=float, metavar="DEG",
                         help="view from this many degrees above the horizon, -90..90 (default 25)")
    preview.add_argument("--camera", metavar="PRIM", help="look through this UsdGeom.Camera instead")
    preview.add_argument("--quiet", "-q", action="store_true")

    commands.add_parser("plugin-path", help="print the folder for PXR_PLUGINPATH_NAME")
    return parser


def _vector(text: str):
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z, got {text!r}") from None
    if len(values) != 3 or not any(values):
        raise argparse.ArgumentTypeError(f"expected a non-zero X,Y,Z, got {text!r}")
    return values


def _size(text: str):
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if width <= 0 or height <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive size, got {text!r}")
    return width, height


def blas_kernel_environment(environ, machine: str, cpu_flags: frozenset) -> dict:
    """The variables that give the command one OpenBLAS kernel on every x86-64 Linux processor.

    OpenBLAS (numpy's and scipy's BLAS) picks its kernels by the processor as it loads: SkylakeX on
    AVX-512 parts (Intel's and AMD's), Haswell or Zen on those with AVX2 only. The field solve's LU
    and dot products round their last bits by the kernel, and now and then a float32 value of the
    output moves by one step (one of the mouse's 224,339 root directions), so a farm of mixed
    processors would write different bytes. ``{"OPENBLAS_CORETYPE": BLAS_KERNEL}`` on x86-64 whose
    flags (``cpu_flags``: Linux's, empty elsewhere) have AVX2 and FMA, every such server of the last
    ten years, unless ``environ`` names a kernel already (that choice stands); else nothing.
    """
    if "OPENBLAS_CORETYPE" in environ or machine.lower() != "x86_64":
        return {}
    return {"OPENBLAS_CORETYPE": BLAS_KERNEL} if BLAS_KERNEL_NEEDS <= cpu_flags else {}


def _cpu_flags() -> frozenset:
    """The first processor's flags (Linux's ``/proc/cpuinfo``); none where it cannot be read."""
    try:
        with open("/proc/cpuinfo", errors="replace") as info:
            for line in info:
                if line.startswith("flags"):
                    return frozenset(line.partition(":")[2].split())
    except OSError:
        pass
    return frozenset()


def numerics() -> str:
    """One line naming what the output's bytes depend on besides the input: USD, numpy and scipy,
    and every OpenBLAS build loaded with the kernel it runs (:func:`blas_kernel_environment`). Two
    machines that print the same line write the same bytes; compare it first when they do not."""
    import numpy
    import scipy
    import scipy.linalg  # noqa: F401  (loads scipy's own OpenBLAS)
    import threadpoolctl
    from pxr import Usd

    blas = []
    for library in threadpoolctl.threadpool_info():
        if library.get("internal_api") == "openblas":
            folder = os.path.basename(os.path.dirname(library.get("filepath") or ""))   # numpy.libs
            owner = f", {folder[:-len('.libs')]}'s" if folder.endswith(".libs") else ""
            blas.append((owner, f"OpenBLAS {library.get('version')} ({library.get('architecture')}{owner})"))
    _, major, minor = Usd.GetVersion()
    # By owner: threadpoolctl lists the libraries in the order it finds them loaded.
    return ", ".join([f"USD {major}.{minor:02d}", f"numpy {numpy.__version__}", f"scipy {scipy.__version__}",
                      *(text for _, text in sorted(blas))])


class _VersionAction(argparse.Action):
    """``--version``: the version, then :func:`numerics` (numpy and USD load only for this)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"usdhair {__version__}\n{numerics()}")
        parser.exit()


def _name_blas_kernel() -> None:
    """Name the kernel (:func:`blas_kernel_environment`) while it can still take effect: before
    numpy is loaded. ``--jobs`` workers inherit it; a process that loaded numpy before keeps its own."""
    if "numpy" not in sys.modules:
        import platform

        os.environ.update(blas_kernel_environment(os.environ, platform.machine(), _cpu_flags()))


def main(argv: list[str] | None = None) -> int:
    _name_blas_kernel()
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "jobs", 0) < 0:
        parser.error("--jobs must be 0 (one per core) or more")
    if getattr(args, "wind", None) and args.method != "wind":
        parser.error("--wind needs --method wind")
    if getattr(args, "make_tx", False) and not args.bake_maps:
        parser.error("--make-tx needs --bake-maps")
    if (getattr(args, "count", None) or 0) < 0:
        parser.error("--count must be 0 (density x area) or more")
    if getattr(args, "max_hairs", None) is not None and args.max_hairs < 1:
        parser.error("--max-hairs must be 1 or more")
    if getattr(args, "camera", None) and (args.azimuth is not None or args.elevation is not None):
        parser.error("--camera looks through a USD camera; it takes no --azimuth or --elevation")
    args.quiet = args.quiet_before or getattr(args, "quiet", False)
    _configure_logging(quiet=args.quiet, debug=args.debug)
    from .errors import HairFieldError

    try:
        return COMMANDS[args.command](args)
    except HairFieldError as exc:
        if args.debug:
            raise
        print(f"usdhair: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("usdhair: interrupted; nothing was written", file=sys.stderr)
        return 130


def _process(args) -> int:
    from .pipeline import process

    result = process(args.input, args.output, bake_maps=args.bake_maps, map_format=args.map_format,
                     make_tx=args.make_tx,
                     method=args.method, count=args.count, max_hairs=args.max_hairs,
                     rest_frame=args.rest_frame, wind_direction=args.wind, jobs=args.jobs,
                     progress=not args.quiet, frames=args.frames, bake_skinning=args.bake_skinning,
                     scheduler=args.scheduler)
    log = logging.getLogger("usd_hairfield")
    for mesh in result.meshes:
        log.info("%s: %d hairs → %s", mesh.mesh_path, mesh.hairs, mesh.hair_path)
    log.info("wrote %s and %s", result.hair_layer, result.groomed_layer)
    return EXIT_OK


def _validate(args) -> int:
    from .validation import validate

    problems = validate(args.input)
    for problem in problems:
        print(problem)
    errors = [p for p in problems if p.is_error]
    if not problems:
        logging.getLogger("usd_hairfield").info("%s: no problems", args.input)
    return EXIT_INVALID if errors else EXIT_OK


def _inspect(args) -> int:
    from .tools.inspect_coat import inspect_file

    print(inspect_file(args.input, as_json=args.json))
    return EXIT_OK


def _preview(args) -> int:
    from .tools.preview import render_preview

    width, height = args.size
    path = render_preview(args.input, args.output, color_by=args.color_by, width=width, height=height,
                          frame=args.frame, guides=args.guides, azimuth=args.azimuth,
                          elevation=args.elevation, camera=args.camera)
    logging.getLogger("usd_hairfield").info("wrote %s", path)
    return EXIT_OK


def _plugin_path(args) -> int:
    from .schema.plugin import plugin_path

    print(plugin_path())
    return EXIT_OK


COMMANDS = {"process": _process, "validate": _validate, "inspect": _inspect, "preview": _preview,
            "plugin-path": _plugin_path}


def _configure_logging(*, quiet: bool, debug: bool) -> None:
    level = logging.DEBUG if debug else logging.WARNING if quiet else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Formatter())
    logger = logging.getLogger("usd_hairfield")
    logger.handlers[:] = [handler]
    logger.setLevel(level)
    logger.propagate = False


class _Formatter(logging.Formatter):
    """``usdhair: message`` for information, ``usdhair: warning: message`` for the rest."""

    def format(self, record: logging.LogRecord) -> str:
        level = "" if record.levelno == logging.INFO else f"{record.levelname.lower()}: "
        return f"usdhair: {level}{record.getMessage()}"


def run() -> None:
    """The ``usdhair`` command: :func:`main`, then the process ends at once with its status.

    By then every file is written and closed (each renamed into place whole), so what a normal
    interpreter exit would add is only tearing down the heap and the libraries: freeing a coat's
    arrays one by one, USD's registries. On the mouse that was 60–90 ms of a second
    (``benchmarks/RESULTS.md``). The standard streams and the log are flushed first; an exception
    that :func:`main` lets through ends the process the usual way, with its traceback.
    """
    status = main()
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):            # a closed pipe or stream: nothing more to say
            pass
    os._exit(status)


if __name__ == "__main__":
    run()
