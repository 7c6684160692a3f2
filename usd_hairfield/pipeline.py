"""The orchestration of the stages for one file:

    USD stage → mesh + constraints → field → roots → hairs → USD layer (+ maps)

``process()`` is the public entry point (the CLI and studio hooks call it).
"""

from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from . import distributed
from .errors import HairFieldError, InputError
from .field.constraints import FieldConstraints
from .field.interpolate import TangentField, solve_field
from .groom.coat import grow_chunk, plan_coat
from .groom.request import CoatRequest, coat_request
from .io import curves as curve_io
from .io import layers
from .io.density_map import painted_density_scale
from .io.guides import define_guides, field_guides
from .mesh.constraints import field_constraints
from .mesh.geometry import normalize_rows
from .mesh.read import MeshInput, find_groomed_meshes, read_mesh_input
from .motion import Motion
from .progress import Progress
from .schema import tokens

log = logging.getLogger("usd_hairfield")

#: Coats above this many hairs are split into curves_0000, curves_0001, … (SPEC §5), grown one by one.
CHUNK_HAIRS = 1_000_000
#: ``--jobs 0`` (the default) uses one process per core, at most this many.
MAX_AUTO_JOBS = 4
#: Coats below this many hairs grow in the main process: forking would cost more than it saves.
MIN_PARALLEL_HAIRS = 50_000
#: Threads that grow one chunk's pieces side by side in the main process, and the fewest hairs
#: worth splitting (the mouse's 224k hairs grow in 0.13 s on two threads instead of 0.3 s).
GROW_THREADS = min(os.cpu_count() or 1, 2)
MIN_THREADED_HAIRS = 20_000
#: Direction maps go to this folder beside the hair layer (SPEC §5).
MAPS_FOLDER = "textures"


@dataclass(frozen=True)
class MeshResult:
    """What happened to one groomed mesh."""

    mesh_path: str
    hair_path: str
    hairs: int
    hair_types: dict
    warnings: tuple[str, ...] = ()
    direction_map: str | None = None


@dataclass(frozen=True)
class ProcessResult:
    """The files written and the meshes groomed."""

    input_path: Path
    hair_layer: Path
    groomed_layer: Path
    meshes: tuple[MeshResult, ...] = field(default_factory=tuple)

    @property
    def hairs(self) -> int:
        return sum(m.hairs for m in self.meshes)


@dataclass(frozen=True)
class ProcessOptions:
    """How to process a file (the ``usdhair process`` flags).

    Attributes
    ----------
    bake_maps : bake direction maps for every mesh with ``primvars:st`` (else only where
        ``hairfield:bakeDirectionMap`` is on).
    map_format : ``exr``, ``png`` or ``tif``.
    make_tx : also write a mip-mapped ``.tx`` of every direction map (OpenImageIO's make_texture).
    method : ``field`` (the paper's method) or ``wind`` (its control experiment).
    max_hairs : refuse coats above this many hairs per mesh.
    rest_frame : time code of the rest pose for deforming meshes.
    wind_direction : world-space direction of the ``wind`` method (default: down, −upAxis).
    jobs : worker processes for the fields and the hair (0 = one per core, at most
        :data:`MAX_AUTO_JOBS`); the output is the same for any value. The default is 1: on two
        cores, shipping grown chunks back from workers costs about what it saves
        (``benchmarks/RESULTS.md``); more meshes or more cores gain more.
    progress : show a progress display on a terminal.
    frames : ``"A:B"`` or ``(A, B)``: write only the value clips of frames A…B (inclusive) of moving
        hair; the hair and groomed layers are the same whichever frames are computed (SPEC §10).
    bake_skinning : write the hair of UsdSkel-rigged meshes as value clips, without a skel binding.
    scheduler : address of a running Dask distributed scheduler: the meshes' fields and plans and the
        frames' hair run there as tasks (same bytes as a local run); None runs here.
    """

    bake_maps: bool = False
    map_format: str = "exr"
    make_tx: bool = False
    method: str = "field"
    max_hairs: int | None = None
    rest_frame: float | None = None
    wind_direction: tuple | None = None
    jobs: int = 1
    progress: bool = False
    frames: str | tuple | None = None
    bake_skinning: bool = False
    scheduler: str | None = None


def process(input_path: str | os.PathLike, hair_layer: str | os.PathLike | None = None,
            **options) -> ProcessResult:
    """Grow hair on every mesh with HairFieldAPI in ``input_path``; write the hair and groomed layers.

    Parameters
    ----------
    input_path : the shot or asset (any USD format). Never modified.
    hair_layer : the hair layer to write (default ``<stem>.hair.usdc`` beside the input).
    **options : the fields of :class:`ProcessOptions`.

    Raises
    ------
    HairFieldError
        With file, prim and problem; nothing is written then.
    """
    opts = ProcessOptions(**options)
    if opts.method not in ("field", "wind"):
        raise InputError(f"unknown method {opts.method!r} (use 'field' or 'wind')")
    if opts.jobs < 0:
        raise InputError(f"jobs must be 0 (one per core) or more (got {opts.jobs})")
    jobs = opts.jobs or min(os.cpu_count() or 1, MAX_AUTO_JOBS)
    input_path = Path(input_path)
    hair_path, groomed_path = layers.output_paths(input_path, hair_layer)
    input_layer = layers.open_input(input_path)
    layers.check_writable(hair_path)
    stage, hair = layers.authoring_stage(input_layer)
    written_maps: list[Path] = []
    tasks = distributed.runner(opts.scheduler)  # an unreachable scheduler fails here, before any work
    try:
        mesh_jobs = [_read_job(prim, opts) for prim in _groomable(stage, input_path)]
        motion = Motion(stage, hair_path, frames=opts.frames, bake_skinning=opts.bake_skinning,
                        runner=tasks)
        motion.prepare(mesh_jobs)
        computed = (tasks.map(_compute, mesh_jobs) if opts.scheduler
                    else parallel_map(_compute, mesh_jobs, jobs))
        results = []
        with Progress(sum(plan.n_hairs for _, plan, _ in computed) or 1, "usdhair: grooming",
                      enabled=opts.progress) as bar:
            for job, (tangent_field, plan, warnings) in zip(mesh_jobs, computed):
                for message in warnings:
                    log.warning(message)
                results.append(_write_mesh(stage, job, tangent_field, plan, list(warnings), opts,
                                           jobs, hair_path, written_maps, bar, motion))
        motion.finish()
        layers.save_layers(hair, input_path, hair_path, groomed_path)
    except BaseException as exc:
        for written in written_maps:  # an error leaves no new file behind
            written.unlink(missing_ok=True)
        if isinstance(exc, HairFieldError):
            raise exc.located(file=str(input_path))
        raise
    finally:
        tasks.close()
    return ProcessResult(input_path, hair_path, groomed_path, tuple(results))


@dataclass(frozen=True, eq=False)
class _MeshJob:
    """One mesh read from the stage: everything its field and coat are computed from (picklable)."""

    prim_path: str
    source: MeshInput
    constraints: FieldConstraints
    down: np.ndarray
    request: CoatRequest


def _groomable(stage: Usd.Stage, input_path: Path) -> list[Usd.Prim]:
    prims = find_groomed_meshes(stage)
    if not prims:
        log.warning("%s: no Mesh with %s; the hair layer will be empty", input_path,
                    tokens.HAIR_FIELD_API)
    groomable = []
    for prim in prims:
        if prim.IsInstanceProxy():
            _skip_instance(prim)
        else:
            groomable.append(prim)
    return groomable


def _read_job(prim: Usd.Prim, opts: ProcessOptions) -> _MeshJob:
    source = read_mesh_input(prim, rest_time=opts.rest_frame)
    time = Usd.TimeCode.Default() if source.rest_time is None else Usd.TimeCode(source.rest_time)
    down = to_mesh_local(prim, world_down(source.up_axis), time)
    wind = down if opts.wind_direction is None else to_mesh_local(prim, opts.wind_direction, time)
    request = coat_request(source, method=opts.method, max_hairs=opts.max_hairs, wind_direction=wind,
                           density_scale=painted_density_scale(source))
    constraints = field_constraints(source.mesh, source.vertex_constraint, source.face_constraint,
                                    source.edge_constraint, source.edge_weight)
    return _MeshJob(str(prim.GetPath()), source, constraints, down, request)


def _compute(job: _MeshJob):
    """The field and the coat's plan of one mesh: pure arrays, so it can run in a worker process.

    Returns ``(field or None, plan, warnings)``.
    """
    warnings: list[str] = []
    try:
        tangent_field = (_solve(job.source, job.constraints, job.down, warnings)
                         if job.request.method == "field" else None)
        plan = plan_coat(job.source.mesh, tangent_field, job.request)
    except HairFieldError as exc:
        raise exc.located(prim=job.prim_path)
    return tangent_field, plan, tuple(warnings)


def parallel_map(function, items: list, jobs: int) -> list:
    """``[function(item) for item in items]``, in up to ``jobs`` forked worker processes.

    Results come back in order, so the output never depends on ``jobs``. Workers are forked so
    that they inherit the parent's arrays instead of receiving pickled copies.
    """
    if jobs <= 1 or len(items) <= 1:
        return [function(item) for item in items]
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(min(jobs, len(items))) as pool:
        return pool.map(function, items, chunksize=1)


_SHARED_CHUNK_INPUT: tuple | None = None


def _grow_shared_chunk(bounds: tuple[int, int]):
    mesh, tangent_field, plan = _SHARED_CHUNK_INPUT
    return grow_chunk(mesh, tangent_field, plan, *bounds)


def grow_chunks(mesh, tangent_field, plan, ranges: list[tuple[int, int]], jobs: int):
    """Yield the coat chunk of every ``(start, stop)`` range, in order.

    With ``jobs`` > 1 the chunks grow in forked worker processes (a single large range is cut into
    ``jobs`` pieces grown side by side and joined). In one process each chunk grows in
    :data:`GROW_THREADS` threaded pieces: numpy releases the GIL on the large array operations of
    the shapes, so the cores share the work without copying anything. A hair's curve depends only
    on the plan and its index, so the bytes are the same however the work is cut.
    """
    global _SHARED_CHUNK_INPUT
    hairs = sum(stop - start for start, stop in ranges)
    if jobs <= 1 or hairs < MIN_PARALLEL_HAIRS:
        for start, stop in ranges:
            yield _grow_threaded(mesh, tangent_field, plan, start, stop)
        return
    import multiprocessing

    pieces = ranges if len(ranges) > 1 else _cut(*ranges[0], jobs)
    _SHARED_CHUNK_INPUT = (mesh, tangent_field, plan)  # inherited by the forked workers
    try:
        with multiprocessing.get_context("fork").Pool(min(jobs, len(pieces))) as pool:
            if len(ranges) == 1:
                yield join_coats(pool.map(_grow_shared_chunk, pieces))
            else:
                yield from pool.imap(_grow_shared_chunk, pieces)
    finally:
        _SHARED_CHUNK_INPUT = None


def _cut(start: int, stop: int, parts: int) -> list[tuple[int, int]]:
    cuts = np.linspace(start, stop, parts + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:])]


def _grow_threaded(mesh, tangent_field, plan, start: int, stop: int):
    if GROW_THREADS <= 1 or stop - start < MIN_THREADED_HAIRS:
        return grow_chunk(mesh, tangent_field, plan, start, stop)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(GROW_THREADS) as threads:
        return join_coats(list(threads.map(lambda piece: grow_chunk(mesh, tangent_field, plan, *piece),
                                           _cut(start, stop, GROW_THREADS))))


def join_coats(coats: list):
    """One coat of consecutive chunks of the same plan."""
    first = coats[0]
    shared = ("type_names", "type_colors", "region_names")
    return type(first)(**{f.name: getattr(first, f.name) if f.name in shared else
                          np.concatenate([getattr(c, f.name) for c in coats])
                          for f in dataclasses.fields(first)})


def _skip_instance(prim: Usd.Prim) -> None:
    """Meshes inside instances are skipped: USD cannot author on instance proxies."""
    root = prim
    while root and not root.IsInstance():
        root = root.GetParent()
    log.warning("%s: skipped, the mesh is inside the instance %s and USD cannot author hair on "
                "instance proxies; groom the referenced asset itself (its hair is then instanced "
                "with it) or set instanceable = false on %s", prim.GetPath(), root.GetPath(),
                root.GetPath())


def _write_mesh(stage: Usd.Stage, job: _MeshJob, tangent_field, plan, warnings: list,
                opts: ProcessOptions, jobs: int, hair_path: Path, written_maps: list,
                bar: Progress, motion: Motion) -> MeshResult:
    """Author one mesh's hair Xform, curves (chunk by chunk), guides, output relationship and map."""
    prim = stage.GetPrimAtPath(job.prim_path)
    source = job.source
    xform_path = layers.hair_xform_path(prim.GetPath(), tokens.HAIR_SUFFIX)
    hairs_per_type: dict = {}
    hair_xform = UsdGeom.Xform.Define(stage, xform_path)
    layers.copy_local_transform(UsdGeom.Xformable(prim), hair_xform)
    ranges = chunk_ranges(plan.n_hairs)
    chunks = grow_chunks(source.mesh, tangent_field, plan, [(a, b) for _, a, b in ranges], jobs)
    for (name, start, stop), coat in zip(ranges, chunks):
        curves = curve_io.define_curves(stage, str(xform_path.AppendChild(name)), coat, source.mesh,
                                        st=source.st, animated=motion.animated(source))
        motion.add_curves(prim, source, curves, coat)
        for type_name, n in zip(coat.type_names, np.bincount(coat.type_id,
                                                             minlength=len(coat.type_names))):
            hairs_per_type[type_name] = hairs_per_type.get(type_name, 0) + int(n)
        bar.advance(stop - start)
    if tangent_field is not None:
        guides = field_guides(source.mesh, tangent_field.vertex_vectors, tangent_field.vertex_normals,
                              job.constraints)
        define_guides(stage, str(xform_path.AppendChild(tokens.GUIDES)), guides)
    prim.CreateRelationship(tokens.OUTPUT, custom=False).SetTargets([xform_path])
    direction_map = None
    if opts.bake_maps or source.params.bake_direction_map:
        direction_map = _bake_map(prim, source, tangent_field, opts, hair_path, warnings, written_maps)
    return MeshResult(job.prim_path, str(xform_path), int(plan.n_hairs), hairs_per_type,
                      tuple(warnings), direction_map)


def _bake_map(prim, source: MeshInput, tangent_field, opts: ProcessOptions, hair_path: Path,
              warnings, written_maps: list) -> str | None:
    """Bake the mesh's direction map under ``textures/`` beside the hair layer; author its asset."""
    why_not = None
    if source.st is None:
        why_not = "it has no primvars:st"
    elif tangent_field is None:
        why_not = "--method wind has no field to bake"
    if why_not:
        message = f"{source.prim_path}: no direction map baked because {why_not} (the hair is still grown)"
        log.warning(message)
        warnings.append(message)
        return None
    from .io import maps  # OpenImageIO loads only when a map is baked

    relative = f"{MAPS_FOLDER}/{maps.direction_map_name(source.prim_path, opts.map_format)}"
    target = hair_path.parent / relative
    tx = target.with_suffix(".tx")
    existed = {path: path.exists() for path in (target, tx)}
    written = maps.bake_direction_map(source.mesh, source.st, tangent_field, target,
                                      resolution=source.params.direction_map_resolution,
                                      file_format=opts.map_format, make_tx=opts.make_tx)
    written_maps.extend(path for path, was in existed.items() if not was and path.exists())
    prim.CreateAttribute(tokens.DIRECTION_MAP, Sdf.ValueTypeNames.Asset, custom=False).Set(
        Sdf.AssetPath(f"./{relative}"))
    return str(written)


def chunk_ranges(count: int, chunk: int | None = None):
    """``(prim name, start, stop)`` of every curves prim: ``curves``, or ``curves_0000``, … when large."""
    chunk = CHUNK_HAIRS if chunk is None else chunk
    if count <= chunk:
        return [(tokens.CURVES, 0, count)]
    starts = range(0, count, chunk)
    return [(tokens.CURVES_CHUNK.format(i), s, min(s + chunk, count)) for i, s in enumerate(starts)]


def _solve(source: MeshInput, constraints: FieldConstraints, down: np.ndarray,
           warnings: list) -> TangentField:
    mesh = source.mesh
    tangent_field = solve_field(mesh, constraints, fallback=tuple(down))
    unconstrained = tangent_field.unconstrained_components
    if unconstrained:
        if len(unconstrained) == mesh.n_components:
            message = (f"{source.prim_path}: the mesh has no constraints; hair is combed "
                       f"downwards (-{source.up_axis}, projected onto the skin)")
        else:
            message = (f"{source.prim_path}: {len(unconstrained)} of {mesh.n_components} connected "
                       f"pieces have no constraints (pieces {_pieces(mesh, unconstrained)}); their hair is "
                       f"combed downwards (-{source.up_axis}, projected onto the skin)")
        warnings.append(message)
    return tangent_field


def _pieces(mesh, components) -> str:
    """Name pieces by their first point, which a user can find in a DCC."""
    first_points = [int(np.argmax(mesh.vertex_component == c)) for c in components[:5]]
    text = ", ".join(f"#{c} (point {p})" for c, p in zip(components[:5], first_points))
    return text + (", ..." if len(components) > 5 else "")


def world_down(up_axis: str) -> np.ndarray:
    """The stage's down direction, −upAxis."""
    return np.array([0.0, 0.0, -1.0]) if up_axis == "Z" else np.array([0.0, -1.0, 0.0])


def to_mesh_local(prim: Usd.Prim, direction_world, time) -> np.ndarray:
    """A world-space direction in the mesh's local space, unit length."""
    world = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)
    local = world.GetInverse().TransformDir(Gf.Vec3d(*map(float, direction_world)))
    return normalize_rows(np.array(local, dtype=np.float64)[None])[0]


